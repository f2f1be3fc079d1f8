"""Readers of Motive CSV (1.1, 1.21-1.25), C3D (ezc3d) and TRC, written as those programs write them."""


import numpy as np
import pytest

from handdyn.errors import InputError
from handdyn.recordings import read_recording

META_123 = ("Format Version,1.23,Take Name,Take 2024-03-12 10.15.32 AM,Take Notes,,Capture Frame Rate,120.000000,"
            "Export Frame Rate,120.000000,Capture Start Time,2024-03-12 10.15.32.118 AM,Capture Start Frame,0,"
            "Total Frames in Take,1000,Total Exported Frames,4,Rotation Type,Quaternion,Length Units,{units},"
            "Coordinate Space,Global")


def write(tmp_path, name, lines, newline="\n"):
    path = tmp_path / name
    path.write_bytes(newline.join(lines).encode() + newline.encode())
    return path


def test_motive_123_labelled_markers_blank_cells_and_frames_not_from_zero(tmp_path):
    lines = [
        META_123.format(units="Millimeters"), "",
        ",Type,Marker,Marker,Marker,Marker,Marker,Marker",
        ",Name,Hand:IE,Hand:IE,Hand:IE,Hand:TE,Hand:TE,Hand:TE",
        ",ID,1,1,1,2,2,2",
        ",,Position,Position,Position,Position,Position,Position",
        "Frame,Time (Seconds),X,Y,Z,X,Y,Z",
        "240,2.000000,10.0,20.0,30.0,1.0,2.0,3.0",
        "241,2.008333,11.0,21.0,31.0,,,",
        "242,2.016667,12.0,22.0,32.0,1.2,2.2,3.2",
        "243,2.025000,13.0,23.0,33.0,1.3,2.3,3.3",
    ]
    rec = read_recording(write(tmp_path, "take.csv", lines))
    assert rec.format == "motive-csv" and rec.version == "1.23" and rec.frame_rate == 120
    assert rec.units == "Millimeters" and rec.n_frames == 4
    assert list(rec.frames) == [240, 241, 242, 243] and rec.time[0] == pytest.approx(2.0)
    assert list(rec.markers) == ["Hand:IE", "Hand:TE"]
    assert np.allclose(rec.markers["Hand:IE"][1], [0.011, 0.021, 0.031])
    assert np.all(np.isnan(rec.markers["Hand:TE"][1])) and np.allclose(rec.markers["Hand:TE"][2], [1.2e-3, 2.2e-3, 3.2e-3])
    assert rec.metadata["Take Name"] == "Take 2024-03-12 10.15.32 AM"


def test_motive_11_without_label_words_or_units_field(tmp_path):
    lines = [
        "Format Version,1.1,Take Name,pinch,Capture Frame Rate,100.000000,Export Frame Rate,100.000000,"
        "Capture Start Time,2015-06-01 02.10.11 PM,Total Frames,3,Rotation Type,Quaternion", "",
        ",,Marker,Marker,Marker",
        ",,IE,IE,IE",
        ",,1,1,1",
        ",,Position,Position,Position",
        "Frame,Time,X,Y,Z",
        "0,0.00,0.1,0.2,0.3",
        "1,0.01,0.1,0.2,0.3",
        "2,0.02,0.1,0.2,0.4",
    ]
    rec = read_recording(write(tmp_path, "old.csv", lines))
    assert rec.version == "1.1" and rec.units == "Meters" and rec.frame_rate == 100
    assert np.allclose(rec.markers["IE"][2], [0.1, 0.2, 0.4])


def test_motive_121_rigid_body_with_markers_quality_and_crlf(tmp_path):
    lines = [
        "Format Version,1.21,Take Name,t,Take Notes,,Capture Frame Rate,120.000000,Export Frame Rate,120.000000,"
        "Rotation Type,Quaternion,Length Units,Meters,Coordinate Space,Global", "",
        ",Type,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,"
        "Rigid Body Marker,Rigid Body Marker,Rigid Body Marker,Rigid Body Marker,Marker,Marker,Marker",
        ",Name,Palm,Palm,Palm,Palm,Palm,Palm,Palm,Palm,Palm:Marker1,Palm:Marker1,Palm:Marker1,Palm:Marker1,"
        "Hand:RSP,Hand:RSP,Hand:RSP",
        ",ID,1,1,1,1,1,1,1,1,65537,65537,65537,65537,2,2,2",
        ",,Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Mean Marker Error,"
        "Position,Position,Position,Marker Quality,Position,Position,Position",
        "Frame,Time (Seconds),X,Y,Z,W,X,Y,Z,,X,Y,Z,,X,Y,Z",
        "0,0.000000,0,0,0,1,0.5,1.0,0.2,0.0002,0.51,1.01,0.21,1.0,0.4,0.9,0.1",
        "1,0.008333,0,0,0.1,0.995,0.5,1.0,0.2,0.0002,0.51,1.01,0.21,1.0,0.4,0.9,0.1",
    ]
    rec = read_recording(write(tmp_path, "rb.csv", lines, newline="\r\n"))
    assert set(rec.markers) == {"Palm:Marker1", "Hand:RSP"}
    assert np.allclose(rec.markers["Palm:Marker1"][0], [0.51, 1.01, 0.21])
    body = rec.rigid_bodies["Palm"]
    assert body["rotation_type"] == "Quaternion" and np.allclose(body["rotation"][1], [0, 0, 0.1, 0.995])
    assert np.allclose(body["position"][0], [0.5, 1.0, 0.2])


def test_motive_124_parent_row_euler_rotation_and_unlabelled_markers(tmp_path):
    lines = [
        "Format Version,1.24,Take Name,t,Take Notes,,Capture Frame Rate,240.000000,Export Frame Rate,240.000000,"
        "Rotation Type,XYZ,Length Units,Millimeters,Coordinate Space,Global", "",
        ",Type,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Marker,Marker,Marker",
        ",Name,Hand,Hand,Hand,Hand,Hand,Hand,Unlabeled 1001,Unlabeled 1001,Unlabeled 1001",
        ",ID,1,1,1,1,1,1,1001,1001,1001",
        ",Parent,,,,,,,,,",
        ",,Rotation,Rotation,Rotation,Position,Position,Position,Position,Position,Position",
        "Frame,Time (Seconds),X,Y,Z,X,Y,Z,X,Y,Z",
        "10,0.041667,10.0,-5.0,90.0,100.0,200.0,300.0,1.0,2.0,3.0",
        "11,0.045833,10.5,-5.0,90.0,100.0,200.0,301.0,,,",
    ]
    rec = read_recording(write(tmp_path, "v124.csv", lines))
    assert rec.version == "1.24" and rec.frame_rate == 240
    assert list(rec.markers) == ["Unlabeled 1001"] and np.all(np.isnan(rec.markers["Unlabeled 1001"][1]))
    body = rec.rigid_bodies["Hand"]
    assert body["rotation_type"] == "XYZ" and np.allclose(body["rotation"][1], [10.5, -5.0, 90.0])
    assert np.allclose(body["position"][1], [0.1, 0.2, 0.301])


@pytest.mark.parametrize("version,units,scale", [("1.22", "Millimeters", 1e-3), ("1.25", "Centimeters", 1e-2)])
def test_motive_122_and_125_units(tmp_path, version, units, scale):
    lines = [
        META_123.replace("1.23", version).format(units=units), "",
        ",Type,Marker,Marker,Marker", ",Name,IE,IE,IE", ",ID,1,1,1", ",,Position,Position,Position",
        "Frame,Time (Seconds),X,Y,Z", "0,0.000000,1,2,3", "1,0.008333,1,2,4",
    ]
    rec = read_recording(write(tmp_path, "u.csv", lines))
    assert rec.version == version and np.allclose(rec.markers["IE"][1], np.array([1, 2, 4]) * scale)


def test_c3d_written_with_ezc3d_reads_back(tmp_path):
    ezc3d = pytest.importorskip("ezc3d")
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [200.0]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = ("IE", "TE")
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    points = np.ones((4, 2, 6))
    points[:3, 0, :] = np.arange(18).reshape(3, 6)
    points[:3, 1, 2] = np.nan  # TE occluded in frame 2
    c3d["data"]["points"] = points
    c3d.write(str(tmp_path / "take.c3d"))
    rec = read_recording(tmp_path / "take.c3d")
    assert rec.format == "c3d" and rec.frame_rate == 200 and rec.units == "mm" and rec.n_frames == 6
    assert list(rec.markers) == ["IE", "TE"]
    assert np.allclose(rec.markers["IE"][:, 0], np.arange(6) * 1e-3)
    assert np.all(np.isnan(rec.markers["TE"][2])) and np.allclose(rec.markers["TE"][3], 1e-3)
    assert rec.time[1] == pytest.approx(1 / 200)


def test_trc_as_opensim_writes_it(tmp_path):
    lines = [
        "PathFileType\t4\t(X/Y/Z)\tpinch.trc",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
        "120.00\t120.00\t3\t2\tmm\t120.00\t1\t3",
        "Frame#\tTime\tIE\t\t\tTE\t\t",
        "\t\tX1\tY1\tZ1\tX2\tY2\tZ2",
        "",
        "1\t0.000000\t1.0\t2.0\t3.0\t4.0\t5.0\t6.0",
        "2\t0.008333\t1.1\t2.1\t3.1\t\t\t",
        "3\t0.016667\t1.2\t2.2\t3.2\t4.2\t5.2\t6.2",
    ]
    rec = read_recording(write(tmp_path, "pinch.trc", lines))
    assert rec.format == "trc" and rec.version == "4" and rec.frame_rate == 120 and rec.units == "mm"
    assert list(rec.markers) == ["IE", "TE"]
    assert np.allclose(rec.markers["IE"][2], [1.2e-3, 2.2e-3, 3.2e-3]) and np.all(np.isnan(rec.markers["TE"][1]))


BAD = {
    "not a recording": ("notes.csv", ["hello,world", "1,2"], "not a recording"),
    "unknown suffix": ("take.txt", ["x"], "unknown suffix"),
    "no markers at all": ("rb.csv", [
        META_123.format(units="Millimeters"), "",
        ",Type,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body",
        ",Name,Palm,Palm,Palm,Palm,Palm,Palm,Palm", ",ID,1,1,1,1,1,1,1",
        ",,Rotation,Rotation,Rotation,Rotation,Position,Position,Position",
        "Frame,Time (Seconds),X,Y,Z,W,X,Y,Z", "0,0.0,0,0,0,1,1,2,3", "1,0.008333,0,0,0,1,1,2,3"], "no markers"),
    "inconsistent frame rate": ("jump.csv", [
        META_123.format(units="Millimeters"), "", ",Type,Marker,Marker,Marker", ",Name,IE,IE,IE", ",ID,1,1,1",
        ",,Position,Position,Position", "Frame,Time (Seconds),X,Y,Z",
        "0,0.000000,1,2,3", "1,0.008333,1,2,3", "2,0.050000,1,2,3"], "inconsistent frame rate: frames 1 and 2"),
    "unknown units": ("furlongs.csv", [
        META_123.format(units="Furlongs"), "", ",Type,Marker,Marker,Marker", ",Name,IE,IE,IE", ",ID,1,1,1",
        ",,Position,Position,Position", "Frame,Time (Seconds),X,Y,Z", "0,0.0,1,2,3", "1,0.008333,1,2,3"],
        "unknown length unit 'Furlongs'"),
    "text in a cell": ("text.csv", [
        META_123.format(units="Millimeters"), "", ",Type,Marker,Marker,Marker", ",Name,IE,IE,IE", ",ID,1,1,1",
        ",,Position,Position,Position", "Frame,Time (Seconds),X,Y,Z", "0,0.0,1,2,3", "1,0.008333,1,two,3"],
        "'two' is not a number"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_recordings_raise_input_errors_naming_the_file(tmp_path, case):
    name, lines, message = BAD[case]
    path = write(tmp_path, name, lines)
    with pytest.raises(InputError) as error:
        read_recording(path)
    assert message in str(error.value) and str(path) in str(error.value)


def test_binary_noise_is_not_a_recording(tmp_path):
    for name in ("noise.csv", "noise.c3d", "noise.trc"):
        (tmp_path / name).write_bytes(bytes(range(256)) * 4)
        with pytest.raises(InputError, match="not a recording"):
            read_recording(tmp_path / name)
