"""The receding-horizon loop (``loop.py``) over a task (``task.py``: fixed or scaled timing)."""
