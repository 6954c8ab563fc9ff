"""Evaluation of LQI, LQI + learned residual and direct learned policies, and the
LQI-vs-learned benchmark report (``flapmav report``)."""
