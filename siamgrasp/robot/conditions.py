"""Condition (1) of the paper (Section V-A): success within these of the designed optimum."""

STRICT_POSITION_CM = 1.0
STRICT_ANGLE_DEG = 5.0
