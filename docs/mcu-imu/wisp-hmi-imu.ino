// wisp-hmi IMU sketch: an Arduino or ESP32 with an MPU6050 or ICM-20948 on I2C (or a BNO08x
// through SparkFun's library) speaking the wisp-hmi line protocol on its USB serial port
// (docs/sensors.md, "A microcontroller's IMU"). Read it with
//     hmi run --profile P --source mcu:/dev/ttyACM0?baud=115200
//
// Lines, each ending in '\n':
//   # wisp-hmi imu 1 chip=mpu6050 units=counts acc_lsb_per_g=16384 gyro_lsb_per_dps=131
//   t_us,ax,ay,az,gx,gy,gz
// the header at start and every second; then a sample a line: micros(), then the chip's raw
// counts (units=counts) or m/s^2 and deg/s (units=si). 100 samples a second at 115200 baud is
// about half the line's capacity; for 200 Hz use 230400 and ?baud=230400.
//
// Wiring (I2C): VCC 3.3 V, GND, SDA, SCL (Uno: A4/A5; ESP32: 21/22; the MPU6050's AD0 to GND:
// address 0x68). Choose the chip below.

#include <Wire.h>

#define CHIP_MPU6050 1
#define CHIP_ICM20948 2
#define CHIP_BNO08X 3
#define CHIP CHIP_MPU6050

const unsigned long BAUD = 115200;
const unsigned long PERIOD_US = 10000;  // 100 Hz
const uint8_t ADDR = 0x68;               // MPU6050 with AD0 low; ICM-20948: 0x69 on most boards

#if CHIP == CHIP_BNO08X
#include <SparkFun_BNO08x_Arduino_Library.h>
BNO08x imu;
const char *HEADER = "# wisp-hmi imu 1 chip=bno08x units=si";
float acc[3], gyr[3];
#elif CHIP == CHIP_ICM20948
const char *HEADER = "# wisp-hmi imu 1 chip=icm20948 units=counts acc_lsb_per_g=16384 gyro_lsb_per_dps=131";
#else
const char *HEADER = "# wisp-hmi imu 1 chip=mpu6050 units=counts acc_lsb_per_g=16384 gyro_lsb_per_dps=131";
#endif

void writeRegister(uint8_t reg, uint8_t value) {
  Wire.beginTransmission(ADDR);
  Wire.write(reg);
  Wire.write(value);
  Wire.endTransmission();
}

// n big-endian int16 values from consecutive registers
void readWords(uint8_t reg, int16_t *out, uint8_t n) {
  Wire.beginTransmission(ADDR);
  Wire.write(reg);
  Wire.endTransmission(false);
  Wire.requestFrom(ADDR, (uint8_t)(2 * n));
  for (uint8_t i = 0; i < n; i++) {
    uint8_t hi = Wire.read(), lo = Wire.read();
    out[i] = (int16_t)((hi << 8) | lo);
  }
}

unsigned long next_us, last_header_us;

void setup() {
  Serial.begin(BAUD);
  Wire.begin();
  Wire.setClock(400000);
#if CHIP == CHIP_BNO08X
  imu.begin();
  imu.enableAccelerometer(PERIOD_US / 1000);
  imu.enableGyro(PERIOD_US / 1000);
#elif CHIP == CHIP_ICM20948
  writeRegister(0x7F, 0x00);  // register bank 0
  writeRegister(0x06, 0x01);  // PWR_MGMT_1: awake, best clock; ranges stay +-2 g, +-250 deg/s
#else
  writeRegister(0x6B, 0x01);  // PWR_MGMT_1: awake, the X gyroscope's PLL as the clock
  writeRegister(0x1A, 0x03);  // CONFIG: 44 Hz low-pass
  writeRegister(0x19, 0x09);  // SMPLRT_DIV: 1 kHz / (1 + 9) = 100 Hz
  writeRegister(0x1B, 0x00);  // GYRO_CONFIG: +-250 deg/s, 131 counts per deg/s
  writeRegister(0x1C, 0x00);  // ACCEL_CONFIG: +-2 g, 16384 counts per g
#endif
  Serial.println(HEADER);
  last_header_us = next_us = micros();
}

void loop() {
  unsigned long now = micros();
  if ((long)(now - next_us) < 0) return;
  next_us += PERIOD_US;
  if (now - last_header_us >= 1000000UL) {  // again every second: a late reader learns the format
    Serial.println(HEADER);
    last_header_us = now;
  }
  Serial.print(now);
#if CHIP == CHIP_BNO08X
  if (imu.getSensorEvent()) {
    if (imu.getSensorEventID() == SENSOR_REPORTID_ACCELEROMETER) {
      acc[0] = imu.getAccelX(); acc[1] = imu.getAccelY(); acc[2] = imu.getAccelZ();
    } else if (imu.getSensorEventID() == SENSOR_REPORTID_GYROSCOPE_CALIBRATED) {
      gyr[0] = imu.getGyroX(); gyr[1] = imu.getGyroY(); gyr[2] = imu.getGyroZ();
    }
  }
  for (int i = 0; i < 3; i++) { Serial.print(','); Serial.print(acc[i], 4); }
  for (int i = 0; i < 3; i++) { Serial.print(','); Serial.print(gyr[i] * 57.29578f, 3); }  // rad/s -> deg/s
#else
  int16_t v[7];
#if CHIP == CHIP_ICM20948
  readWords(0x2D, v, 6);  // ACCEL_XOUT_H.. then GYRO_XOUT_H..: acc x, y, z, gyro x, y, z
  int16_t out[6] = {v[0], v[1], v[2], v[3], v[4], v[5]};
#else
  readWords(0x3B, v, 7);  // acc x, y, z, temperature, gyro x, y, z
  int16_t out[6] = {v[0], v[1], v[2], v[4], v[5], v[6]};
#endif
  for (int i = 0; i < 6; i++) { Serial.print(','); Serial.print(out[i]); }
#endif
  Serial.print('\n');
}
