"""grasp-bench: an open, CPU-runnable benchmark harness for generative robotic grasping."""

__version__ = "0.1.0"
