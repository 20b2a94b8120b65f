"""``python -m poseopt``: the same as the ``poseopt`` command."""

from poseopt.cli import main

raise SystemExit(main())
