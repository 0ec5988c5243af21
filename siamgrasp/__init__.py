"""siamgrasp: online self-supervised grasp learning (SSD + Siamese networks) on LeRobot datasets."""

__version__ = "0.1.0"
