"""Sensors as parts with their own rates: noise statistics, holding, delay, bias, presets."""

import math

import numpy as np
import pytest

from quadmpc.simulation import SENSOR_PRESETS, Sensor, SensorSuite

DT = 0.001


def _measure(suite: SensorSuite, x_log: np.ndarray, every: int, seed: int = 0) -> np.ndarray:
    """What a controller calling every ``every`` plant steps reads over the log."""
    sampler = suite.sampler(DT, np.random.default_rng(seed))
    return np.array([sampler.measure(k, x_log) for k in range(0, len(x_log), every)])


def test_noise_statistics_do_not_depend_on_the_reading_period():
    """A 100 Hz sensor read every 2 ms or every 10 ms shows the same samples and the same
    per-sample standard deviation: the noise is drawn per sensor sample."""
    suite = SensorSuite(position=Sensor(rate=100.0, noise=(0.01, 0.02, 0.03)))
    x_log = np.zeros((100_000, 12))
    fast = _measure(suite, x_log, 2)[:, 0:3]  # 500 Hz reader
    slow = _measure(suite, x_log, 10)[:, 0:3]  # 100 Hz reader
    np.testing.assert_array_equal(fast[::5], slow)  # the same sensor samples
    np.testing.assert_array_equal(fast[0::5], fast[4::5])  # held between samples
    n = slow.shape[0]
    std = slow.std(axis=0, ddof=1)
    # The sample std of n Gaussian samples has a relative standard error ≈ 1/sqrt(2n).
    np.testing.assert_allclose(std, [0.01, 0.02, 0.03], rtol=5 / math.sqrt(2 * n))
    np.testing.assert_allclose(slow.mean(axis=0), 0.0, atol=5 * 0.03 / math.sqrt(n))
    # Successive samples are uncorrelated (white).
    r = np.corrcoef(slow[1:, 0], slow[:-1, 0])[0, 1]
    assert abs(r) < 5 / math.sqrt(n)


def test_sample_rate_delay_and_bias():
    t = np.arange(2001) * DT
    x_log = np.zeros((t.size, 12))
    x_log[:, 3] = t  # vx = t: a ramp shows which instant each sample holds
    suite = SensorSuite(velocity=Sensor(rate=50.0, delay=0.005, bias=(0.5, 0.0, 0.0)))
    sampler = suite.sampler(DT, np.random.default_rng(1))
    for k in (0, 4, 19, 20, 39, 1999):
        j = k // 20  # a sample every 20 plant steps
        shown = max(0, j * 20 - 5) * DT  # of the state 5 ms earlier
        assert sampler.measure(k, x_log)[3] == pytest.approx(shown + 0.5), k
    # Unmeasured groups are ideal: the true value at every step.
    np.testing.assert_array_equal(sampler.measure(7, x_log)[[0, 6, 9]], x_log[7, [0, 6, 9]])


def test_a_seed_reproduces_the_noise_and_sensors_draw_independently():
    suite = SensorSuite.preset("noisy")
    x_log = np.zeros((1001, 12))
    a, b = _measure(suite, x_log, 10, seed=3), _measure(suite, x_log, 10, seed=3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, _measure(suite, x_log, 10, seed=4))
    # The position and velocity noise are not the same draw scaled.
    assert abs(np.corrcoef(a[:, 0], a[:, 3])[0, 1]) < 0.35


def test_long_runs_draw_noise_in_chunks_with_the_same_values():
    suite = SensorSuite(rate=Sensor(noise=0.1))  # every plant step
    x_log = np.zeros((10_000, 12))
    sampler = suite.sampler(DT, np.random.default_rng(5))
    seen = np.array([sampler.measure(k, x_log)[9:12] for k in range(x_log.shape[0])])
    # The rate sensor is the last of the four children of the run's generator.
    child = np.random.default_rng(5).spawn(4)[3]
    np.testing.assert_allclose(seen, 0.1 * child.standard_normal((x_log.shape[0], 3)))


def test_every_sensor_reads_its_own_samples_through_a_window_of_the_log():
    """Four noisy sensors with their own rates, delays and biases, read at every plant
    step through a moving window of the log (as the simulator does): each sample ``j`` is
    the state at ``j·period − delay`` plus that sensor's noise ``j`` and bias, its noise
    drawn in chunks from its own generator (several sensors cross a chunk at once)."""
    suite = SensorSuite(
        position=Sensor(rate=500.0, noise=0.1, delay=0.003),
        velocity=Sensor(noise=(0.2, 0.3, 0.4), bias=(0.0, 1.0, -1.0)),
        attitude=Sensor(rate=250.0, noise=0.3, bias=0.01, delay=0.001),
        rate=Sensor(noise=0.4),
    )
    n, seed = 9000, 7
    x_full = np.random.default_rng(0).standard_normal((n, 12))
    sampler = suite.sampler(DT, np.random.default_rng(seed))
    assert sampler.history == 4  # the position sensor: a period of 2 steps less one, delay 3
    noise = [c.standard_normal((n, 3)) for c in np.random.default_rng(seed).spawn(4)]
    sensors = [  # (period, delay, std, bias) in steps
        (2, 3, 0.1, 0.0),
        (1, 0, np.array([0.2, 0.3, 0.4]), np.array([0.0, 1.0, -1.0])),
        (4, 1, 0.3, 0.01),
        (1, 0, 0.4, 0.0),
    ]
    got = np.array(
        [sampler.measure(k, x_full[max(0, k - 10) : k + 1], max(0, k - 10)) for k in range(n)]
    )
    k = np.arange(n)
    for g, (period, delay, std, bias) in enumerate(sensors):
        j = k // period
        want = x_full[np.maximum(0, j * period - delay), 3 * g : 3 * g + 3] + (
            noise[g][j] * std + bias
        )
        np.testing.assert_allclose(got[:, 3 * g : 3 * g + 3], want, rtol=0, atol=1e-15)


def test_presets_and_changes():
    assert set(SENSOR_PRESETS) == {"ideal", "motion-capture", "noisy", "gps"}
    assert SensorSuite.preset("ideal").ideal and not SensorSuite.preset("noisy").ideal
    noisy = SensorSuite.preset("noisy")
    assert noisy.position.noise == 0.01 and noisy.velocity.noise == 0.02
    assert noisy.attitude.noise == pytest.approx(math.radians(0.2))
    assert noisy.rate.noise == pytest.approx(math.radians(0.5))
    changed = SensorSuite.preset("noisy", position={"noise": 0.005})
    assert changed.position.noise == 0.005 and changed.position.rate == noisy.position.rate


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: Sensor(rate=-1.0), "rate"),
        (lambda: Sensor(noise=-0.1), "noise"),
        (lambda: Sensor(noise=(0.1, 0.2)), "noise"),
        (lambda: Sensor(delay=-0.01), "delay"),
        (lambda: SensorSuite.preset("vicon"), "unknown sensor suite 'vicon'"),
        (lambda: SensorSuite.preset("noisy", gps={"rate": 1.0}), "gps: unknown sensor"),
        (
            lambda: SensorSuite(position=Sensor(rate=300.0)).sampler(DT, np.random.default_rng()),
            "sensors.position.rate",
        ),
    ],
)
def test_bad_sensors_name_the_field(make, message):
    with pytest.raises(ValueError, match=message):
        make()
