"""Photo metadata: generated JPEGs carrying EXIF and DJI XMP are read to the right camera."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, TiffImagePlugin

from uasnav.errors import ConfigError
from uasnav.link.recorded.camera_csv import read_camera_csv, row_for
from uasnav.link.recorded.photo import decode_photo, dji_tags, photo_size_px, read_photo_metadata

R = TiffImagePlugin.IFDRational


def _xmp(attributes: dict[str, str]) -> bytes:
    body = " ".join(f'drone-dji:{k}="{v}"' for k, v in attributes.items())
    return (
        '<?xpacket begin="\ufeff" id="W5M0MpCehiHzreSzNTczkc9d"?>'
        '<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">'
        '<rdf:Description rdf:about="DJI Meta Data" xmlns:tiff="http://ns.adobe.com/tiff/1.0/" '
        f'xmlns:drone-dji="http://www.dji.com/drone-dji/1.0/" {body}/>'
        '</rdf:RDF></x:xmpmeta><?xpacket end="w"?>'
    ).encode()


def _dms(value_deg: float) -> tuple[R, R, R]:
    value = abs(value_deg)
    degrees = int(value)
    minutes = int((value - degrees) * 60)
    seconds = (value - degrees - minutes / 60) * 3600
    return R(degrees, 1), R(minutes, 1), R(round(seconds * 10000), 10000)


def _jpeg(
    path: Path,
    size=(400, 300),
    *,
    xmp: bytes | None = None,
    focal_mm=None,
    focal_35=None,
    plane_res=None,
    gps=None,
):
    rng = np.random.default_rng(0)
    image = Image.fromarray(rng.integers(0, 255, (size[1], size[0], 3), dtype=np.uint8))
    exif = Image.Exif()
    exif[271], exif[272] = "DJI", "FC6310"
    ifd = exif.get_ifd(0x8769)
    if focal_mm is not None:
        ifd[37386] = R(round(focal_mm * 100), 100)
    if focal_35 is not None:
        ifd[41989] = focal_35
    if plane_res is not None:
        ifd[41486], ifd[41487], ifd[41488] = R(plane_res, 1), R(plane_res, 1), 4  # per mm
    if gps is not None:
        lat, lon = gps
        g = exif.get_ifd(0x8825)
        g[1], g[2] = ("N" if lat >= 0 else "S"), _dms(lat)
        g[3], g[4] = ("E" if lon >= 0 else "W"), _dms(lon)
    kwargs = {"exif": exif}
    if xmp is not None:
        kwargs["xmp"] = xmp
    image.save(path, quality=90, **kwargs)
    return path


def test_a_dji_jpeg_is_read_to_its_camera(tmp_path: Path) -> None:
    xmp = _xmp(
        {
            "GpsLatitude": "+40.0123456",
            "GpsLongitude": "-83.0234567",
            "RelativeAltitude": "+96.20",
            "GimbalRollDegree": "+0.00",
            "GimbalPitchDegree": "-65.10",
            "GimbalYawDegree": "-120.40",
            "FlightYawDegree": "+10.0",
        }
    )
    # 24 mm equivalent on a 400 px wide photo: f = 24 / 36 * 400 = 266.7 px.
    photo = _jpeg(tmp_path / "DJI_0001.JPG", xmp=xmp, focal_35=24, gps=(1.0, 2.0))
    meta = read_photo_metadata(photo)
    assert (meta.width_px, meta.height_px) == (400, 300)
    assert meta.make == "DJI" and meta.model == "FC6310"
    assert meta.fx_px == pytest.approx(24 / 36 * 400) and meta.fy_px == meta.fx_px
    assert (meta.cx_px, meta.cy_px) == (199.5, 149.5)
    assert meta.focal_source == "exif 35 mm equivalent"
    assert math.degrees(meta.gimbal_pitch_rad) == pytest.approx(-65.1)
    assert math.degrees(meta.gimbal_yaw_rad) == pytest.approx(-120.4)  # the gimbal's, not the aircraft's
    assert math.degrees(meta.gimbal_roll_rad) == pytest.approx(0.0)
    assert meta.relative_altitude_m == pytest.approx(96.2)
    # XMP degrees win over the (less precise, here deliberately different) EXIF GPS.
    assert (meta.latitude_deg, meta.longitude_deg) == pytest.approx((40.0123456, -83.0234567))
    assert meta.gps_source == "xmp"


def test_focal_length_from_the_focal_plane_and_the_dji_calibration(tmp_path: Path) -> None:
    # 8.8 mm at 250 px/mm on the focal plane: 2200 px (a 1" sensor's 13.2 mm over 3300 px).
    photo = _jpeg(tmp_path / "a.jpg", focal_mm=8.8, plane_res=250, focal_35=24, gps=(-33.5, 151.25))
    meta = read_photo_metadata(photo)
    assert meta.fx_px == pytest.approx(2200.0) and meta.focal_source == "exif focal plane"
    assert meta.latitude_deg == pytest.approx(-33.5, abs=1e-6) and meta.longitude_deg == pytest.approx(
        151.25, abs=1e-6
    )
    assert meta.gps_source == "exif" and not meta.has_attitude
    calibrated = _xmp(
        {
            "CalibratedFocalLength": "3666.67",
            "CalibratedOpticalCenterX": "201.5",
            "CalibratedOpticalCenterY": "148",
        }
    )
    meta = read_photo_metadata(_jpeg(tmp_path / "b.jpg", xmp=calibrated, focal_mm=8.8, plane_res=250))
    assert meta.fx_px == pytest.approx(3666.67) and (meta.cx_px, meta.cy_px) == (201.5, 148.0)
    dewarp = _xmp({"DewarpData": "2024-01-01;3700.1,3699.8,12.3,-8.4,-0.11,0.01,0.0001,-0.0001,-0.02"})
    meta = read_photo_metadata(_jpeg(tmp_path / "c.jpg", xmp=dewarp))
    assert (meta.fx_px, meta.fy_px) == pytest.approx((3700.1, 3699.8))
    assert (meta.cx_px, meta.cy_px) == pytest.approx((199.5 + 12.3, 149.5 - 8.4))
    assert meta.focal_source == "xmp DewarpData"


def test_xmp_as_elements_in_a_hand_built_app1_segment(tmp_path: Path) -> None:
    packet = (
        b'<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF><rdf:Description>'
        b"<drone-dji:GimbalPitchDegree>-90/1</drone-dji:GimbalPitchDegree>"
        b"<drone-dji:GimbalYawDegree>45.5</drone-dji:GimbalYawDegree>"
        b"<drone-dji:RelativeAltitude>+61.0</drone-dji:RelativeAltitude>"
        b"<drone-dji:Latitude>12.5</drone-dji:Latitude><drone-dji:Longitude>-4.25</drone-dji:Longitude>"
        b"</rdf:Description></rdf:RDF></x:xmpmeta>"
    )
    plain = tmp_path / "plain.jpg"
    Image.fromarray(np.full((30, 40, 3), 128, np.uint8)).save(plain)
    data = plain.read_bytes()
    payload = b"http://ns.adobe.com/xap/1.0/\x00" + packet
    segment = b"\xff\xe1" + struct.pack(">H", len(payload) + 2) + payload
    photo = tmp_path / "elements.jpg"
    photo.write_bytes(data[:2] + segment + data[2:])  # right after SOI
    meta = read_photo_metadata(photo)
    assert math.degrees(meta.gimbal_pitch_rad) == pytest.approx(-90.0)
    assert math.degrees(meta.gimbal_yaw_rad) == pytest.approx(45.5)
    assert meta.relative_altitude_m == 61.0
    assert (meta.latitude_deg, meta.longitude_deg) == (12.5, -4.25)
    assert not meta.has_intrinsics  # no focal length anywhere: the CSV must give it


def test_the_xmp_is_read_by_pattern_not_parsed_as_xml() -> None:
    # An entity bomb is text to the pattern: nothing expands.
    bomb = '<!DOCTYPE x [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;">]><x:xmpmeta drone-dji:GimbalPitchDegree="-80">&b;</x:xmpmeta>'
    assert dji_tags(bomb) == {"GimbalPitchDegree": "-80"}


def test_photos_are_size_capped_from_the_header_and_decoded_reduced(tmp_path: Path) -> None:
    photo = _jpeg(tmp_path / "p.jpg", size=(800, 600))
    assert photo_size_px(photo) == (800, 600)
    with pytest.raises(ConfigError, match="MP"):
        photo_size_px(photo, max_pixels=100_000)
    with pytest.raises(ConfigError, match="MP"):
        decode_photo(photo, max_pixels=100_000)
    assert decode_photo(photo).shape == (600, 800, 3)
    assert decode_photo(photo, reduce=4).shape == (150, 200, 3)
    broken = tmp_path / "broken.jpg"
    broken.write_bytes(b"\xff\xd8\xff\xe0 not really a jpeg")
    with pytest.raises(ConfigError, match=r"broken\.jpg"):
        read_photo_metadata(broken)


CSV_HEADER = "file,fx_px,fy_px,cx_px,cy_px,roll_deg,pitch_deg,yaw_deg,height_m,east_m,north_m\n"


def test_the_camera_csv(tmp_path: Path) -> None:
    path = tmp_path / "cameras.csv"
    path.write_text(
        CSV_HEADER + "a.jpg,400,400,319.5,239.5,0,-70,30,60,10.5,-4\nb.jpg,500,500,320,240,1,-90,0,55,,\n"
    )
    rows = read_camera_csv(path)
    a = row_for(rows, tmp_path / "a.jpg")
    assert a is not None and math.degrees(a.pitch_rad) == pytest.approx(-70.0)
    assert (a.east_m, a.north_m) == (10.5, -4.0)
    assert math.isnan(rows["b.jpg"].east_m)


@pytest.mark.parametrize(
    ("row", "message"),
    [
        ("a.jpg,abc,400,319.5,239.5,0,-70,30,60,,", "column fx_px = 'abc' is not a number"),
        ("a.jpg,400,400,319.5,239.5,0,-70,30,-5,,", "column height_m = -5"),
        ("a.jpg,400,400,319.5,239.5,0,-70,30,,,", "column height_m is empty"),
        ("a.jpg,400,400,319.5,239.5,0,-70,30,60,3,", "east_m and north_m go together"),
        ("a.jpg,0,400,319.5,239.5,0,-70,30,60,,", "fx_px = 0"),
    ],
)
def test_a_bad_camera_csv_value_is_one_clear_error(tmp_path: Path, row: str, message: str) -> None:
    path = tmp_path / "cameras.csv"
    path.write_text(CSV_HEADER + row + "\n")
    with pytest.raises(ConfigError, match="line 2") as error:
        read_camera_csv(path)
    assert message in str(error.value)
    path.write_text("file,fx_px\na.jpg,1\n")
    with pytest.raises(ConfigError, match="lacks columns fy_px"):
        read_camera_csv(path)
