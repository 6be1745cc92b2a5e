"""The dataset writer (minesim) and reader (localizer) agree on the format, bit for bit."""

from __future__ import annotations

from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest

from localizer.errors import DatasetError
from localizer.io.dataset import load_dataset
from localizer.types import CameraFrame, ImuSample, OdometrySample
from minesim.dataset import DatasetRecorder
from minesim.errors import OutputExistsError

K = [[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]]
T_BODY_CAM = np.eye(4).tolist()
META = {
    "scenario": "unit",
    "seed": 7,
    "camera": {"width_px": 64, "height_px": 48, "K": K, "T_body_cam": T_BODY_CAM},
}


def _record(root: Path, rng: np.random.Generator, n: int = 50) -> dict[str, np.ndarray]:
    gyro = rng.normal(size=(n, 3))
    accel = rng.normal(size=(n, 3)) + np.array([0.0, 0.0, 9.81])
    odom = rng.normal(size=(n, 2))
    t_ns = (np.arange(n) * 10_000_000 + 1_234_567_890_123).astype(np.int64)
    with DatasetRecorder(root, META) as rec:
        for i in range(n):
            rec.write_imu(t_ns[i], gyro[i], accel[i])
            rec.write_odometry(t_ns[i], odom[i, 0], odom[i, 1])
            rec.write_groundtruth(t_ns[i], [i * 0.1, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])
            if i % 10 == 0:
                rec.write_frame(t_ns[i], rng.integers(0, 255, size=(48, 64, 3), dtype=np.uint8))
    return {"t_ns": t_ns, "gyro": gyro, "accel": accel, "odom": odom}


def test_round_trip_is_exact_and_time_ordered(tmp_path: Path) -> None:
    truth = _record(tmp_path / "ds", np.random.default_rng(1))
    ds = load_dataset(tmp_path / "ds")
    assert ds.meta.complete and ds.meta.seed == 7 and ds.meta.scenario == "unit"
    np.testing.assert_array_equal(ds.imu_t_ns, truth["t_ns"])
    np.testing.assert_array_equal(ds.imu[:, :3], truth["gyro"])
    np.testing.assert_array_equal(ds.imu[:, 3:], truth["accel"])
    np.testing.assert_array_equal(ds.odom, truth["odom"])
    np.testing.assert_allclose(ds.gt_t_s, truth["t_ns"] / 1e9, rtol=0, atol=1e-9)
    assert len(ds.frame_files) == 5
    np.testing.assert_array_equal(ds.meta.camera.K, np.array(K))

    msgs = list(ds.messages())
    times = [m.t_s for m in msgs]
    assert times == sorted(times)
    assert sum(isinstance(m, ImuSample) for m in msgs) == 50
    assert sum(isinstance(m, OdometrySample) for m in msgs) == 50
    frames = [m for m in msgs if isinstance(m, CameraFrame)]
    assert len(frames) == 5 and all(Path(f.image_path).is_file() for f in frames)


def test_same_seed_gives_identical_files(tmp_path: Path) -> None:
    _record(tmp_path / "a", np.random.default_rng(3))
    _record(tmp_path / "b", np.random.default_rng(3))
    for rel in ("imu0/data.csv", "odom0/data.csv", "cam0/data.csv", "groundtruth.tum"):
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes()


def test_existing_dataset_is_not_overwritten_without_force(tmp_path: Path) -> None:
    _record(tmp_path / "ds", np.random.default_rng(1), n=5)
    with pytest.raises(OutputExistsError):
        DatasetRecorder(tmp_path / "ds", META)
    DatasetRecorder(tmp_path / "ds", META, force=True).close()
    assert load_dataset(tmp_path / "ds").imu.shape == (0, 6)


def test_interrupted_recording_keeps_rows_and_is_marked_incomplete(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    with pytest.raises(KeyboardInterrupt), DatasetRecorder(root, META) as rec:
        for i in range(20):
            rec.write_imu(i * 10_000_000, [0.0, 0.0, 0.1], [0.0, 0.0, 9.81])
        raise KeyboardInterrupt
    ds = load_dataset(root)
    assert not ds.meta.complete
    assert ds.meta.raw["incomplete_reason"] == "KeyboardInterrupt"
    assert ds.imu.shape == (20, 6)


def test_crash_mid_row_loses_only_the_torn_row(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    rec = DatasetRecorder(root, META)
    for i in range(10):
        rec.write_imu(i * 10_000_000, [0.0, 0.0, 0.1], [0.0, 0.0, 9.81])
    # Simulate a process killed while a row was half written: no close(), torn tail.
    with open(root / "imu0" / "data.csv", "a", encoding="utf-8") as f:
        f.write("100000000,0.0,0.")
    ds = load_dataset(root)
    assert not ds.meta.complete and ds.imu.shape == (10, 6)
    assert any("truncated" in w for w in ds.warnings)


def test_reader_names_file_and_line_of_a_bad_row(tmp_path: Path) -> None:
    _record(tmp_path / "ds", np.random.default_rng(1), n=5)
    path = tmp_path / "ds" / "odom0" / "data.csv"
    lines = path.read_text().splitlines()
    lines[3] = lines[3] + ",extra"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DatasetError, match=r"odom0/data.csv:4: expected 3 columns"):
        load_dataset(tmp_path / "ds")


def test_reader_drops_duplicated_and_out_of_order_rows_and_reports_them(tmp_path: Path) -> None:
    data = _record(tmp_path / "ds", np.random.default_rng(1), n=12)
    path = tmp_path / "ds" / "imu0" / "data.csv"
    lines = path.read_text().splitlines()  # line 1 is the header, data row i on line i + 2
    lines[2], lines[3] = lines[3], lines[2]  # rows 1 and 2 swapped: row 1 (line 4) is late
    lines.insert(6, lines[5])  # row 4 written twice (lines 6 and 7)
    path.write_text("\n".join(lines) + "\n")
    odom = tmp_path / "ds" / "odom0" / "data.csv"
    rows = odom.read_text().splitlines()
    odom.write_text("\n".join(rows[:4] + rows[9:]) + "\n")  # a gap: rows 3-7 missing
    ds = load_dataset(tmp_path / "ds")
    kept = [0, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]  # row 1 dropped: behind row 2, already kept
    assert ds.imu_t_ns.tolist() == data["t_ns"][kept].tolist()
    assert np.array_equal(ds.imu[:, :3], data["gyro"][kept])
    assert np.all(np.diff(ds.imu_t_ns) > 0)
    assert "imu0/data.csv: line 4 dropped (stamp out of order)" in ds.warnings
    assert "imu0/data.csv: line 7 dropped (duplicated stamp)" in ds.warnings
    assert ds.dropped == {"imu0": {"stamp out of order": 1, "duplicated stamp": 1}}
    assert ds.odom_t_ns.tolist() == data["t_ns"][[0, 1, 2, 8, 9, 10, 11]].tolist()
    msgs = list(ds.messages(with_frames=False))
    assert all(a.t_s <= b.t_s for a, b in pairwise(msgs))


def test_drop_report_lists_a_few_and_counts_the_rest(tmp_path: Path) -> None:
    _record(tmp_path / "ds", np.random.default_rng(1), n=20)
    path = tmp_path / "ds" / "odom0" / "data.csv"
    lines = path.read_text().splitlines()
    lines = lines[:2] + [x for line in lines[2:] for x in (line, line)]  # every row twice
    path.write_text("\n".join(lines) + "\n")
    ds = load_dataset(tmp_path / "ds")
    assert ds.odom.shape == (20, 2)
    assert "odom0/data.csv: lines 4, 6, 8, 10, 12 and 14 more dropped (duplicated stamp)" in (
        ds.warnings)
    assert ds.dropped == {"odom0": {"duplicated stamp": 19}}


def test_missing_folder_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match=r"no meta\.yaml"):
        load_dataset(tmp_path / "nothing")
