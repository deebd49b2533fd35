"""Evaluation: monocular VO, trajectory metrics, the Table-I comparison."""
