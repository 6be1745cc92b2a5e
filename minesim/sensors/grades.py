"""Named IMU grades: datasheet figures turned into Kalibr noise parameters.

Datasheets give a noise density and a *bias instability* B (the flat floor of the Allan
deviation, from flicker noise). Kalibr's model has no flicker term, only a bias random walk
K, so a grade chooses the K whose modelled Allan deviation has the datasheet's floor:
with white noise N and random walk K, sigma^2(tau) = N^2/tau + K^2 tau/3 has its minimum
sigma_min^2 = 2 N K / sqrt(3) at tau = sqrt(3) N / K; the flicker floor of a bias
instability B is sigma_min = B sqrt(2 ln 2 / pi) ~ 0.664 B (IEEE Std 952-1997, annex C).
Hence K = sqrt(3) (0.664 B)^2 / (2 N).

Turn-on biases are the residual after the start-up standstill calibration the vehicle's
ECU performs; datasheets rarely give that, so those figures are assumptions (say so when
you report them).
"""

from __future__ import annotations

import math

from minesim.sensors.imu import ImuNoiseParams

STANDARD_GRAVITY_M_S2 = 9.80665
_FLICKER_FLOOR = math.sqrt(2.0 * math.log(2.0) / math.pi)  # sigma_min / B, ~0.664


def random_walk_from_bias_instability(noise_density: float, bias_instability: float) -> float:
    """Bias random walk K whose (white + random walk) Allan floor equals the datasheet's.

    Units: noise density per sqrt(Hz), bias instability in the rate's unit (rad/s or
    m/s^2); the result is in that unit per second per sqrt(Hz).
    """
    if not (noise_density > 0.0 and bias_instability > 0.0):
        raise ValueError(
            "noise_density and bias_instability must be > 0,"
            f" got {noise_density} and {bias_instability}"
        )
    sigma_min = _FLICKER_FLOOR * bias_instability
    return math.sqrt(3.0) * sigma_min**2 / (2.0 * noise_density)


_DEG = math.pi / 180.0
_DEG_PER_HOUR = _DEG / 3600.0
_MICRO_G = 1e-6 * STANDARD_GRAVITY_M_S2

# Xsens MTi-1 datasheet: gyro 0.007 deg/s/sqrt(Hz), in-run bias stability 10 deg/h;
# accelerometer 120 ug/sqrt(Hz), 0.03 mg.
_MTI1_GYRO_N = 0.007 * _DEG  # 1.22e-4 rad/s/sqrt(Hz)
_MTI1_ACCEL_N = 120.0 * _MICRO_G  # 1.18e-3 m/s^2/sqrt(Hz)

# Bosch BMI088-class consumer/automotive MEMS: gyro 0.014 deg/s/sqrt(Hz), accelerometer
# 175 ug/sqrt(Hz); bias instabilities of 20 deg/h and 0.1 mg are assumptions for this class.
_AUTO_GYRO_N = 0.014 * _DEG
_AUTO_ACCEL_N = 175.0 * _MICRO_G

IMU_GRADES: dict[str, ImuNoiseParams] = {
    # Default: an industrial MEMS unit, Xsens MTi-1 class.
    "industrial_mems": ImuNoiseParams(
        gyro_noise_density_rad_s_rthz=_MTI1_GYRO_N,
        gyro_random_walk_rad_s2_rthz=random_walk_from_bias_instability(
            _MTI1_GYRO_N, 10.0 * _DEG_PER_HOUR
        ),  # 7.4e-6 rad/s^2/sqrt(Hz)
        accel_noise_density_m_s2_rthz=_MTI1_ACCEL_N,
        accel_random_walk_m_s3_rthz=random_walk_from_bias_instability(
            _MTI1_ACCEL_N, 30.0 * _MICRO_G
        ),  # 2.8e-5 m/s^3/sqrt(Hz)
        gyro_turn_on_bias_rad_s=0.005 * _DEG,  # assumed: 18 deg/h after standstill calibration
        accel_turn_on_bias_m_s2=0.005,  # assumed: 0.5 mg
    ),
    # Analog Devices ADIS16448, as in the EuRoC MAV dataset (its published imu.yaml: Kalibr
    # figures directly).
    "adis16448": ImuNoiseParams(
        gyro_noise_density_rad_s_rthz=1.6968e-4,
        gyro_random_walk_rad_s2_rthz=1.9393e-5,
        accel_noise_density_m_s2_rthz=2.0e-3,
        accel_random_walk_m_s3_rthz=3.0e-3,
        gyro_turn_on_bias_rad_s=0.01 * _DEG,  # assumed; EuRoC gives none
        accel_turn_on_bias_m_s2=0.01,  # assumed
    ),
    # A noisier consumer/automotive MEMS (see the BMI088-class figures above).
    "automotive_mems": ImuNoiseParams(
        gyro_noise_density_rad_s_rthz=_AUTO_GYRO_N,
        gyro_random_walk_rad_s2_rthz=random_walk_from_bias_instability(
            _AUTO_GYRO_N, 20.0 * _DEG_PER_HOUR
        ),
        accel_noise_density_m_s2_rthz=_AUTO_ACCEL_N,
        accel_random_walk_m_s3_rthz=random_walk_from_bias_instability(
            _AUTO_ACCEL_N, 100.0 * _MICRO_G
        ),
        gyro_turn_on_bias_rad_s=0.02 * _DEG,  # assumed
        accel_turn_on_bias_m_s2=0.02,  # assumed
    ),
    # No error at all: for debugging and for tests that isolate physics.
    "ideal": ImuNoiseParams(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
}


def imu_grade(name: str) -> ImuNoiseParams:
    """The noise parameters of a named grade. Raises KeyError listing the known names."""
    try:
        return IMU_GRADES[name]
    except KeyError:
        raise KeyError(
            f"unknown IMU grade {name!r}; known grades: {', '.join(sorted(IMU_GRADES))}"
        ) from None
