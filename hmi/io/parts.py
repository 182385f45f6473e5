"""The WISP's parts and their datasheet figures (paper: "IMU sensor design").

The nominal sensitivities are what a calibration starts from ("initialized with the
factory specified bias and scale factors", paper: "Accelerometer calibration"); the
simulator builds its chips around the same figures.
"""

GRAVITY_MPS2 = 9.81  # the paper's |g|

ZERO_COUNTS = 2048.0  # every output's zero sits near mid-scale of the 12-bit range
# Kionix KXP74: +-2 g, 0.66 V/g ratiometric at 3.3 V into 12 bits -> 819 counts per g
ACC_COUNTS_PER_MPS2 = 819.0 / GRAVITY_MPS2
ACC_RANGE_MPS2 = 2 * GRAVITY_MPS2
# InvenSense IDG-300: +-500 deg/s, 2 mV/(deg/s) into 12 bits at 3.0 V -> 2.73 counts
GYRO_COUNTS_PER_DPS = 2.7307
GYRO_RANGE_DPS = 500.0
# Aichi AMI601: about 10 counts per microtesla, +-200 uT
MAG_COUNTS_PER_UT = 10.0
MAG_RANGE_UT = 200.0
