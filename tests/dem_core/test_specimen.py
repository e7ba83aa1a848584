"""Two-layer specimens: reproducible from a seed, cached by their specification, no
overlaps beyond the tolerance, the solid fraction reported as built."""

import math

import numpy as np
import pytest

from dem_core import InvalidSpecError
from dem_core.kernels.neighbors import build_pairs
from dem_core.specimen import CORE, SKIN, SpecimenSpec, generate, specimen

SMALL = SpecimenSpec(length_m=0.012, core_particle_diameter_m=0.002,
                     skin_particle_diameter_m=0.001)


def test_same_seed_same_packing_other_seed_other_packing():
    a, b = generate(SMALL), generate(SMALL)
    assert np.array_equal(a.positions_m, b.positions_m)
    assert not np.array_equal(a.positions_m,
                              generate(SpecimenSpec(**{**SMALL.__dict__, "seed": 1})).positions_m)


def test_layers_overlaps_and_solid_fraction():
    packing = generate(SMALL)
    pos, radius = packing.positions_m, packing.radii_m
    first, second = build_pairs(pos, radius, 0.0)
    reach = radius[first] + radius[second]
    overlap = (reach - np.linalg.norm(pos[second] - pos[first], axis=1)) / reach
    assert overlap.max() < SMALL.overlap_tolerance
    rho = np.hypot(pos[:, 1], pos[:, 2])
    core_radius = SMALL.diameter_m / 2 - SMALL.skin_thickness_m
    assert rho[packing.layer == CORE].max() <= core_radius
    assert rho[packing.layer == SKIN].min() >= core_radius
    assert np.all(rho + radius <= SMALL.diameter_m / 2 * (1 + 1e-9))
    assert np.all((pos[:, 0] >= radius * (1 - 1e-9))
                  & (pos[:, 0] <= SMALL.length_m - radius * (1 - 1e-9)))
    solid = np.sum(4 / 3 * np.pi * radius**3) / (math.pi * (SMALL.diameter_m / 2) ** 2
                                                * SMALL.length_m)
    assert packing.solid_fraction == pytest.approx(solid)
    assert 0.45 < packing.solid_fraction <= SMALL.solid_fraction


def test_packings_are_cached_by_their_specification(tmp_path, monkeypatch):
    monkeypatch.setenv("BONDCAL_SPECIMEN_CACHE", str(tmp_path))
    spec = SpecimenSpec(**{**SMALL.__dict__, "seed": 5})
    first = specimen(spec)
    files = list(tmp_path.glob("*.npz"))
    assert [f.stem for f in files] == [spec.key()]
    assert specimen(spec) is first  # the in-process cache
    from dem_core import specimen as module
    module._MEMORY.clear()
    again = specimen(spec)  # from the file
    assert np.array_equal(again.positions_m, first.positions_m)
    assert again.solid_fraction == first.solid_fraction
    assert spec.key() != SpecimenSpec(**{**SMALL.__dict__, "seed": 6}).key()


@pytest.mark.parametrize("field, value", [("diameter_m", 0.0), ("skin_thickness_m", 0.01),
                                          ("solid_fraction", 0.9),
                                          ("particle_size_spread", 0.7)])
def test_bad_specifications_name_their_field(field, value):
    with pytest.raises(InvalidSpecError, match=rf"specimen\.{field}"):
        generate(SpecimenSpec(**{**SMALL.__dict__, field: value}))
