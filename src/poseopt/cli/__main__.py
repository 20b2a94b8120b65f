"""``python -m poseopt.cli``: the same as the ``poseopt`` command."""

from poseopt.cli import main

if __name__ == "__main__":  # (not when compare's side-by-side workers import it as "__mp_main__")
    raise SystemExit(main())
