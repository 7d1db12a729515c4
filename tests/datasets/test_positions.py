"""Position files, metric and GPS, and ground truth from two of them."""

import math

import numpy as np
import pytest

from skvprseq.datasets import ground_truth_from_position_files, load_positions


def test_positions_by_header(tmp_path):
    (tmp_path / "xy.csv").write_text("x,y\n1.5,2\n3,4\n")
    np.testing.assert_array_equal(load_positions(tmp_path / "xy.csv"), [[1.5, 2], [3, 4]])
    (tmp_path / "ins.csv").write_text("timestamp,northing,easting,altitude\n0,10,20,1\n1,11,21,1\n")
    np.testing.assert_array_equal(load_positions(tmp_path / "ins.csv"), [[20, 10], [21, 11]])
    (tmp_path / "bare.txt").write_text("5 6\n7 8\n")
    np.testing.assert_array_equal(load_positions(tmp_path / "bare.txt"), [[5, 6], [7, 8]])
    (tmp_path / "named.csv").write_text("t,px,py\n0,1,2\n")
    np.testing.assert_array_equal(
        load_positions(tmp_path / "named.csv", columns=("px", "py")), [[1, 2]]
    )
    np.testing.assert_array_equal(load_positions(tmp_path / "named.csv", columns=(2, 1)), [[2, 1]])
    with pytest.raises(ValueError, match="found no position columns"):
        load_positions(tmp_path / "named.csv")
    with pytest.raises(ValueError, match="no column named 'pz'"):
        load_positions(tmp_path / "named.csv", columns=("px", "pz"))


def test_lat_lon_positions_give_metric_distances(tmp_path):
    (tmp_path / "gps.csv").write_text("latitude,longitude\n59.0,10.0\n59.001,10.0\n59.0,10.002\n")
    ecef = load_positions(tmp_path / "gps.csv")
    assert ecef.shape == (3, 3)

    def haversine(lat1, lon1, lat2, lon2, radius=6371008.8):
        p1, p2 = math.radians(lat1), math.radians(lat2)
        dp, dl = p2 - p1, math.radians(lon2 - lon1)
        a = math.sin(dp / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
        return 2 * radius * math.asin(math.sqrt(a))

    north = np.linalg.norm(ecef[1] - ecef[0])
    east = np.linalg.norm(ecef[2] - ecef[0])
    # The ellipsoid and the sphere agree to within half a percent at these distances.
    assert north == pytest.approx(haversine(59.0, 10.0, 59.001, 10.0), rel=5e-3)
    assert east == pytest.approx(haversine(59.0, 10.0, 59.0, 10.002), rel=5e-3)


def test_ground_truth_from_position_files(oracle, tmp_path):
    rng = np.random.default_rng(0)
    query, reference = rng.uniform(0, 20, (15, 2)), rng.uniform(0, 20, (25, 2))
    np.savetxt(tmp_path / "q.csv", query, delimiter=",", header="easting,northing", comments="")
    np.savetxt(tmp_path / "r.csv", reference, delimiter=",", header="x,y", comments="")
    gt = ground_truth_from_position_files(tmp_path / "q.csv", tmp_path / "r.csv", radius=4.0)
    np.testing.assert_array_equal(gt.toarray(), oracle.within_radius(query, reference, 4.0))
    (tmp_path / "gps.csv").write_text("lat,lon\n" + "59,10\n" * 25)
    with pytest.raises(ValueError, match="different kinds of positions"):
        ground_truth_from_position_files(tmp_path / "q.csv", tmp_path / "gps.csv", radius=4.0)


@pytest.mark.parametrize(
    "rows, message",
    [
        ("95,10\n", r"latitude must be in degrees in \[-90, 90\], got 95 in data row 1"),
        ("59,400\n", r"longitude must be in degrees in \[-180, 360\], got 400 in data row 1"),
        ("nan,10\n", "latitude must be finite: row 1 holds NaN or inf"),
        ("59,inf\n", "longitude must be finite: row 1 holds NaN or inf"),
    ],
)
def test_impossible_gps_values_name_the_file(tmp_path, rows, message):
    (tmp_path / "gps.csv").write_text("lat,lon\n59,10\n" + rows)
    with pytest.raises(ValueError, match=f"gps.csv: {message}"):
        load_positions(tmp_path / "gps.csv")


def test_nan_positions_name_the_file(tmp_path):
    (tmp_path / "xy.csv").write_text("x,y\n1,2\n3,nan\n")
    with pytest.raises(ValueError, match=r"xy\.csv: positions must be finite: row 1 holds NaN"):
        load_positions(tmp_path / "xy.csv")
    with pytest.raises(ValueError, match=r"xy\.csv: positions must be finite"):
        ground_truth_from_position_files(tmp_path / "xy.csv", tmp_path / "xy.csv", radius=1.0)


@pytest.mark.parametrize(
    "columns, error, message",
    [
        ((1.7, 0), TypeError, r"columns must be an int in the range \[0, inf\), got 1\.7"),
        ((True, 0), TypeError, r"columns must be an int in the range \[0, inf\), got True"),
        ((-1, 0), ValueError, r"columns must be an int in the range \[0, inf\), got -1"),
        (
            "xy",
            ValueError,
            r"The 'columns' parameter of load_positions must be an array-like or None\. Got 'xy'",
        ),
        ((0,), ValueError, "columns must be a pair"),
    ],
)
def test_position_columns_are_checked(tmp_path, columns, error, message):
    (tmp_path / "named.csv").write_text("t,px,py\n0,1,2\n")
    with pytest.raises(error, match=message):
        load_positions(tmp_path / "named.csv", columns=columns)
