"""The elbow arm orthosis of paper 000: tracking, disturbance rejection, 2-minute fatigue, EMD and
recruitment identification (the step protocol), antagonist gain tuning and calibration."""
