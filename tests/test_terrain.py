"""The terrain model (plant_exudyn/terrain.py) alone, without Exudyn: heights, the ISO 8608
roughness against the standard's PSD, the enveloping contact against a circle's envelope,
the height-field file and the ground description's refusals."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from plant_exudyn.terrain import (
    ISO8608_CUT,
    ISO8608_GD,
    ISO8608_N0,
    Bump,
    GroundSpecError,
    HeightField,
    Roughness,
    SideSlope,
    Terrain,
    TerrainError,
    TerrainModel,
    parse_ground,
    read_height_field,
    roughness_grid,
)

R = 0.33  # the ISM's wheel radius [m]


def _step(height: float = 0.1, at: float = 1.0, dx: float = 1e-3) -> HeightField:
    """A step of ``height`` [m] at x = ``at``, on a grid of ``dx`` along x."""
    xs = np.arange(0.0, 3.0 + dx / 2, dx)
    z = np.where(xs >= at - dx / 2, height, 0.0)
    return HeightField(0.0, -2.0, dx, 4.0, np.vstack([z, z]))


def _centre_height(model: TerrainModel, x: float, contact: int = 0, z: float = 0.0) -> float:
    """Where a rigid disc of radius R centred at (x, 0), at height ``z`` [m] (which tells
    the stretches of its rim near the ground), touches its contact plane: the height of
    its centre [m] (the plane at distance R along the normal)."""
    points, normals = model.contact_planes(
        np.array([[x, 0.0, z]]), np.array([[0.0, 1.0, 0.0]]), np.array([R])
    )
    q, n = points[0, contact], normals[0, contact]
    return float(q[2] + (R - n[0] * (x - q[0]) - n[1] * (0.0 - q[1])) / n[2])


def test_a_rigid_disc_over_a_step_follows_the_circle_s_envelope():
    """The centre of a disc touching the deeper of its contacts is on the envelope of a
    circle rolling over a 100 mm step: R before, h + sqrt(R^2 - d^2) against the edge at
    distance d, R + h on top (to 0.1 mm), and never the height under the centre."""
    model = TerrainModel(Terrain(field=_step()))
    for x in np.arange(0.5, 1.4, 0.01):
        d = 1.0 - x
        envelope = R + 0.1 if d <= 0 else max(R, 0.1 + math.sqrt(R * R - d * d)) if d < R else R
        heights = [_centre_height(model, x, j, z=envelope) for j in (0, 1)]  # the disc touching
        assert max(heights) == pytest.approx(envelope, abs=1e-4), x
    assert _centre_height(model, 0.9, z=R) > R + 0.08  # the height under the centre would give R
    # a disc against the edge also stands on the ground below it: two contacts
    points, _ = model.contact_planes(
        np.array([[0.78, 0.0, R - 0.002]]), np.array([[0.0, 1.0, 0.0]]), np.array([R])
    )
    assert sorted(round(float(p[0]), 2) for p in points[0]) == pytest.approx([0.78, 1.0], abs=0.01)


def test_a_disc_across_a_rut_has_two_contacts_at_its_edges():
    """A 0.3 m wide, 0.1 m deep rut under the centre: the disc stands on both edges (two
    contact planes whose normals lean towards each other), not on the rut's bottom."""
    i = np.arange(2001)  # x = -1 + i mm: the rut's bottom from -149 to 149 mm, its edges at +-150 mm
    z = np.where(np.abs(i - 1000) < 150, -0.1, 0.0)
    model = TerrainModel(Terrain(field=HeightField(-1.0, -1.0, 1e-3, 2.0, np.vstack([z, z]))))
    rest = math.sqrt(R * R - 0.15**2)  # the centre's height on both edges
    points, normals = model.contact_planes(
        np.array([[0.0, 0.0, rest]]), np.array([[0.0, 1.0, 0.0]]), np.array([R])
    )
    assert sorted(round(float(p[0]), 3) for p in points[0]) == pytest.approx([-0.15, 0.15], abs=2e-3)
    assert normals[0, 0, 0] * normals[0, 1, 0] < 0.0  # one leans forward, the other back
    # the centre rests sqrt(R^2 - 0.15^2) above the edges, as a circle across the rut does
    assert _centre_height(model, 0.0, 0, z=rest) == pytest.approx(rest, abs=2e-4)
    assert _centre_height(model, 0.0, 1, z=rest) == pytest.approx(rest, abs=2e-4)


def test_on_smooth_ground_the_contact_is_the_tangent_plane_under_the_centre():
    model = TerrainModel(Terrain(slope=SideSlope(0.0, 10.0, 0.3)))
    x, y = np.array([4.0, 20.0]), np.array([0.6, -0.5])
    points, normals = model.contact_planes(
        np.column_stack([x, y, [0.4, 0.4]]), np.tile([0.0, 1.0, 0.0], (2, 1)), np.array([R, R])
    )
    z, gx, gy = model.smooth_plane(x, y)
    expected = np.column_stack([-gx, -gy, np.ones(2)]) / np.sqrt(1 + gx**2 + gy**2)[:, None]
    np.testing.assert_allclose(normals[:, 0], expected, atol=1e-12)
    np.testing.assert_allclose(points[:, 0, 2], z, atol=1e-12)
    assert points[0, 1, 2] < -5.0  # no second contact: its plane far below
    assert gy[1] == pytest.approx(math.tan(0.3), abs=1e-12)  # on the slope: z = y tan 0.3


def test_the_side_slope_rises_smoothly_from_flat_ground():
    s = SideSlope(x_start=10.0, transition=5.0, angle=0.2)
    x = np.array([0.0, 10.0, 12.5, 15.0, 40.0])
    np.testing.assert_allclose(s.theta(x), [0.0, 0.0, 0.1, 0.2, 0.2], atol=1e-15)
    _, rate = s.theta_and_rate(np.array([10.0, 12.5, 15.0]))
    assert rate[0] == rate[2] == 0.0 and rate[1] == pytest.approx(0.2 * 30 / 5 / 16)  # smoothstep's slope
    model = TerrainModel(Terrain(slope=s))
    e = 1e-6
    for x0 in (11.0, 13.7):
        _, gx, _ = model.smooth_plane(np.array([x0]), np.array([0.8]))
        numeric = (
            model.height(np.array([x0 + e]), np.array([0.8]))
            - model.height(np.array([x0 - e]), np.array([0.8]))
        ) / (2 * e)
        assert gx[0] == pytest.approx(numeric[0], rel=1e-6)


def test_bumps_are_cosine_profiles_limited_across_the_path():
    model = TerrainModel(Terrain(bumps=(Bump(1.0, 0.4, 0.1, 0.0, 2.0), Bump(3.0, 1.0, -0.05))))
    x = np.array([1.2, 1.1, 1.2, 3.5, 0.5])
    y = np.array([0.5, 0.5, -0.5, -9.0, 0.5])
    np.testing.assert_allclose(model.height(x, y), [0.1, 0.05, 0.0, -0.05, 0.0], atol=1e-12)


def _line_psd(z: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """The one-sided PSD [m^3] of each row of ``z`` (periodic), averaged over the rows."""
    n = z.shape[1]
    spectrum = np.abs(np.fft.rfft(z, axis=1)) ** 2 * 2.0 * spacing / n
    return np.fft.rfftfreq(n, spacing), spectrum.mean(axis=0)


@pytest.mark.heavy
def test_iso8608_roughness_has_the_class_psd_along_any_line():
    """The PSD of the profiles along x (2048 rows of a 102.4 m class C field) against ISO
    8608's Gd(n) = Gd(n0) (n / n0)^-2, averaged in octave bands over 0.05-2.8 cycle/m:
    within 10 % of it times sqrt(1 - n^2 / K^2), the line PSD of an isotropic field whose
    2D spectrum ends at K, and within 5 % of Gd(n) itself below 1.6 cycle/m; the other
    classes are the same field scaled by 2 a class (Gd by 4)."""
    r = Roughness("C", seed=3, length=1e4)
    grid = roughness_grid(r)
    n, psd = _line_psd(grid, r.spacing)
    n, psd = n[1:], psd[1:]  # without the mean
    gd = ISO8608_GD["C"] * (n / ISO8608_N0) ** -2.0
    cut = gd * np.sqrt(np.clip(1.0 - (n / ISO8608_CUT) ** 2, 0.0, None))  # the 2D spectrum's cut (terrain.py)
    for lo, hi in ((0.05, 0.1), (0.1, 0.2), (0.2, 0.4), (0.4, 0.8), (0.8, 1.6), (1.6, 2.8)):
        band = (n >= lo) & (n < hi)
        assert psd[band].mean() / cut[band].mean() == pytest.approx(1.0, abs=0.1), lo
    band = (n >= 0.05) & (n < 1.6)
    assert psd[band].mean() / gd[band].mean() == pytest.approx(1.0, abs=0.05)
    for other, scale in (("A", 0.25), ("E", 4.0)):
        np.testing.assert_allclose(
            roughness_grid(Roughness(other, 3, 1e4, period=12.8)),
            scale * roughness_grid(Roughness("C", 3, 1e4, period=12.8)),
            rtol=1e-12,
            atol=1e-15,
        )


@pytest.mark.heavy
def test_the_left_and_right_tracks_have_the_coherence_of_an_isotropic_surface():
    """Two tracks 0.95 m apart: their coherence, estimated over the field, against the one an
    isotropic surface of the same PSD gives (computed from the 2D PSD by integration):
    near 1 at long wavelengths, falling at short ones, within 0.1 at each of four bands."""
    r = Roughness("C", seed=5, length=1e4)
    grid = roughness_grid(r)
    k = round(0.95 / r.spacing)
    a, b = np.fft.rfft(grid, axis=1), np.fft.rfft(np.roll(grid, -k, axis=0), axis=1)
    n = np.fft.rfftfreq(grid.shape[1], r.spacing)
    cross = (a * np.conj(b)).mean(axis=0)
    coherence = np.abs(cross) ** 2 / ((np.abs(a) ** 2).mean(axis=0) * (np.abs(b) ** 2).mean(axis=0))
    m = np.linspace(-ISO8608_CUT, ISO8608_CUT, 200001)
    for lo in (0.02, 0.1, 0.3, 1.0):
        band = (n >= lo) & (n < 1.5 * lo)
        expected = []
        for f in n[band]:
            kappa = np.hypot(f, m)
            s2 = np.where((kappa >= 0.011) & (kappa <= ISO8608_CUT), kappa**-3.0, 0.0)
            expected.append((np.trapezoid(s2 * np.cos(2 * np.pi * m * 0.95), m) / np.trapezoid(s2, m)) ** 2)
        assert coherence[band].mean() == pytest.approx(np.mean(expected), abs=0.1), lo
    assert coherence[(n >= 0.02) & (n < 0.03)].mean() > 0.8 > coherence[(n >= 1.0) & (n < 1.5)].mean()


def test_the_same_seed_gives_the_same_roughness_bit_for_bit():
    a, b = (roughness_grid(Roughness("C", 7, 100.0, period=12.8)) for _ in range(2))
    assert np.array_equal(a, b) and not np.array_equal(
        a, roughness_grid(Roughness("C", 8, 100.0, period=12.8))
    )


def test_roughness_fades_in_and_out_and_the_slopes_are_its_own():
    model = TerrainModel(Terrain(roughness=Roughness("D", 1, length=50.0, fade=2.0, period=12.8)))
    x = np.array([-1.0, 0.0, 51.0, 10.0])
    z = model.height(x, np.zeros(4))
    assert z[0] == z[1] == z[2] == 0.0 and z[3] != 0.0
    e, xs, ys = 1e-7, np.array([1.0131, 20.0071]), np.array([0.3127, -1.2229])  # inside cells
    _, gx, gy = model.smooth_plane(xs, ys)
    assert gx == pytest.approx((model.height(xs + e, ys) - model.height(xs - e, ys)) / (2 * e), rel=1e-5)
    assert gy == pytest.approx((model.height(xs, ys + e) - model.height(xs, ys - e)) / (2 * e), rel=1e-5)


def _csv(path: Path, rows: list[tuple], header: str = "x,y,z") -> Path:
    path.write_text(header + "\n" + "\n".join(",".join(map(str, r)) for r in rows) + "\n")
    return path


def test_a_height_field_file_is_read_in_any_row_order_with_its_grip(tmp_path):
    rows = [(x, y, 0.1 * x + 0.01 * y, 0.5 + 0.1 * x) for y in (0.0, 1.0, 2.0) for x in (0.0, 0.5, 1.0)]
    field = read_height_field(_csv(tmp_path / "f.csv", rows[::-1], "x,y,z,mu"))
    model = TerrainModel(Terrain(field=field), mu=0.9)
    assert model.height(np.array([0.75]), np.array([1.5]))[0] == pytest.approx(0.075 + 0.015)
    assert model.grip(np.array([0.25, 5.0]), np.array([0.5, 0.5])).tolist() == pytest.approx([0.525, 0.9])


@pytest.mark.parametrize(
    ("rows", "header", "says"),
    [
        ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], "x,y,z", "a point is missing or repeated"),
        ([(0, 0, 0), (1, 0, 0), (3, 0, 0), (0, 1, 0), (1, 1, 0), (3, 1, 0)], "x,y,z", "not regular"),
        ([(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, "nan")], "x,y,z", "not a finite number"),
        ([(0, 0, 0), (1, 0, 0)], "x,y,z", "at least 2 distinct"),
        ([(0, 0, 0, 0.0), (1, 0, 0, 1), (0, 1, 0, 1), (1, 1, 0, 1)], "x,y,z,mu", "mu must be > 0"),
        ([(0, 0, 0)], "x,z,y", "header must be x,y,z"),
        ([(0, 0), (1, 0, 0)], "x,y,z", "row 2 has 2 values"),
    ],
)
def test_a_bad_height_field_file_is_refused_saying_why(tmp_path, rows, header, says):
    with pytest.raises(TerrainError, match=says) as err:
        read_height_field(_csv(tmp_path / "bad.csv", rows, header))
    assert "bad.csv" in str(err.value)


@pytest.mark.parametrize(
    ("doc", "key", "says"),
    [
        ({"iso8608": {"class": "Z", "seed": 1, "length": 10.0}}, "iso8608.class", "not an ISO 8608 class"),
        ({"bump": [{"x_start": 1.0, "length": 0.0, "height": 0.1}]}, "bump[0].length", "outside its range"),
        (
            {"bump": [{"x_start": 1.0, "length": 1.0, "height": 0.1, "wide": 2}]},
            "bump[0].wide",
            "unknown key",
        ),
        ({"slope": {"x_start": 1.0, "transition": 1.0}}, "slope.angle", "missing"),
        (
            {"patch": [{"x_min": 0, "x_max": 10, "mu": 0.5}, {"x_min": 5, "x_max": 20, "mu": 0.8}]},
            "patch[1]",
            "overlaps patch[0]",
        ),
        ({"ditch": []}, "ditch", "unknown section"),
        ({"file": {"path": "/no/such/terrain.csv"}}, "file.path", "cannot be read"),
    ],
)
def test_a_bad_ground_description_names_its_key(doc, key, says):
    with pytest.raises(GroundSpecError, match=re.escape(says)) as err:
        parse_ground(json.dumps(doc))
    assert err.value.key == key


def test_patches_that_meet_edge_to_edge_or_share_a_grip_are_accepted():
    doc = {
        "patch": [
            {"x_min": 0, "x_max": 10, "mu": 0.5},
            {"x_min": 10, "x_max": 20, "mu": 0.8},
            {"x_min": 5, "x_max": 8, "y_min": -1, "y_max": 1, "mu": 0.5},
        ]
    }
    assert len(parse_ground(json.dumps(doc))["patches"]) == 3
