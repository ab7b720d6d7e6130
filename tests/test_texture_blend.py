"""The albedo texture's --texture-blend: colours blended across cell borders, exact at the sites, bounded steps; 0 is the old texture."""
from __future__ import annotations

import hashlib
import io

import numpy as np
import pytest
from PIL import Image

import islandkit
from exporters import ExportOptions, export
from exporters.raster import cell_of_pixel_bruteforce
from exporters.texture import blend_width, cell_colors, png_bytes, texture_png
from exporters.water import paint_water
from islandkit import provenance
from islandkit.formats import shared_work


@pytest.fixture(scope="module")
def uplift_island() -> islandkit.Island:
    return islandkit.generate(islandkit.IslandConfig().with_preset("uplift").replace(seed=3, cells=2000))


@pytest.fixture(scope="module")
def exact_1024(uplift_island) -> tuple[np.ndarray, np.ndarray]:
    """The unblended 1024 px texture without rivers, and the cell of every pixel (the KD-tree oracle)."""
    return (_texture(uplift_island, texture_size=1024, texture_blend=0.0, rivers=False),
            cell_of_pixel_bruteforce(uplift_island, 1024))


def _texture(island, **options) -> np.ndarray:
    with shared_work():
        data = texture_png(island, ExportOptions(**options))
    with Image.open(io.BytesIO(data)) as im:
        return np.asarray(im.convert("RGB")).astype(np.int64)


# sha256 of the decoded RGB pixels of texture_png on main before --texture-blend existed (commit
# 0512fa0; its bytes, sha256 4de5ed25... and 92c362d0..., were Pillow's level-6 encoding; since
# the PNG encoder changed, exporters.pngfile, only the pixels are pinned), for the two islands
# below: blend 0 must give these very pixels. Both are islands whose arrays that commit made too
# (the reference and natural presets; the default uplift island's shape lattice changed since).
MAIN_TEXTURE_PIXELS_SHA256 = {
    "seed7-600": "224cb1311bd9b36f00dd9cfc8acd0a82bafed7f44d12b1b68629f7fcffa4b9f0",
    "natural3-2000-shallow40": "3b6ce03b096059753812aa779914ee1281b1b19fae95853adebdc76d36c27fa5",
}


def _pixels_sha256(data: bytes) -> str:
    with Image.open(io.BytesIO(data)) as im:
        assert im.mode == "RGB"
        return hashlib.sha256(np.asarray(im).tobytes()).hexdigest()


def test_blend_zero_is_pixel_identical_to_the_texture_before_blending():
    # The seed's island as the test fixtures made it at 0512fa0 (seed 7, 600 cells, 10 Lloyd steps).
    seed7 = islandkit.generate(islandkit.IslandConfig().with_preset("reference"), seed=7, cells=600, lloyd=10)
    with shared_work():
        a = texture_png(seed7, ExportOptions(texture_size=512, texture_blend=0.0))
    natural = islandkit.generate(islandkit.IslandConfig().with_preset("natural").replace(seed=3, cells=2000))
    with shared_work():
        b = texture_png(natural, ExportOptions(texture_size=512, shallow_water=40.0, texture_blend=0.0))
    assert _pixels_sha256(a) == MAIN_TEXTURE_PIXELS_SHA256["seed7-600"]
    assert _pixels_sha256(b) == MAIN_TEXTURE_PIXELS_SHA256["natural3-2000-shallow40"]
    # And by its definition: every pixel the colour of the nearest site's cell, water painted over.
    options = ExportOptions(texture_size=512, texture_blend=0.0)
    rgb = cell_colors(seed7)[cell_of_pixel_bruteforce(seed7, 512)]
    with shared_work():
        painted = paint_water(rgb, seed7, options)
    text = {**provenance.text_chunks(seed7),
            "islandkit:image": "biome texture; pixel (0, 0) = canvas (0, 0), x right, y down",
            "islandkit:outline": "false", "islandkit:show_freshwater": "false",
            **({"islandkit:water": "rivers and lakes painted"} if painted is not rgb else {})}
    assert png_bytes(painted, text) == a


def test_blend_is_the_default_and_changes_the_texture(uplift_island):
    assert ExportOptions().texture_blend > 0
    assert not np.array_equal(_texture(uplift_island, texture_size=512),
                              _texture(uplift_island, texture_size=512, texture_blend=0.0))


@pytest.mark.parametrize("blend", [3.0, 8.0])
def test_every_site_keeps_its_cell_colour(uplift_island, exact_1024, blend):
    size = 1024  # 23 pixels a cell: more than 99 % of the sites lie in their own cell's pixel
    exact, cells = exact_1024
    blended = _texture(uplift_island, texture_size=size, texture_blend=blend, rivers=False)
    px = np.clip((uplift_island.sites * (size / uplift_island.canvas_size)).astype(int), 0, size - 1)
    own = cells[px[:, 1], px[:, 0]] == np.arange(uplift_island.n_cells)
    assert own.mean() > 0.99
    at_sites_exact = exact[px[own, 1], px[own, 0]]
    at_sites_blended = blended[px[own, 1], px[own, 0]]
    assert np.array_equal(at_sites_blended, at_sites_exact)
    # ... which is the cell's biome colour (with rivers off, lakes are not painted either).
    assert np.array_equal(at_sites_blended, cell_colors(uplift_island)[np.flatnonzero(own)])
    # With the water painted, lake sites keep the lake colour.
    from exporters.water import LAKE_COLOR
    from islandkit.biomes import hex_to_rgb

    wet = _texture(uplift_island, texture_size=size, texture_blend=blend)
    lake = (np.asarray(uplift_island.cell_data["lake"]) >= 0) & own
    assert lake.sum() > 3
    assert (wet[px[lake, 1], px[lake, 0]] == hex_to_rgb(LAKE_COLOR)).all()
    assert (np.abs(blended - exact).max(axis=2) > 0).mean() > 0.01  # and the borders did change


@pytest.mark.parametrize("blend", [3.0, 6.0])
def test_no_row_jumps_more_than_the_blend_allows(uplift_island, exact_1024, blend):
    """Between neighbouring pixels the colour changes by at most the largest colour difference C
    over the blend width b (the mix weight falls from 1 to 0 over b pixels), plus C over the cell
    spacing s (the linear colours change by at most C across a triangle about s wide), plus
    rounding; without blending the full C jumps at every border between two colours."""
    size = 1024
    exact, _ = exact_1024
    blended = _texture(uplift_island, texture_size=size, texture_blend=blend, rivers=False)
    b = blend_width(size, blend)
    s = size / np.sqrt(uplift_island.n_cells)
    colours = np.unique(exact.reshape(-1, 3), axis=0)
    c = int(np.abs(colours[:, None, :] - colours[None, :, :]).max())
    jump_exact = np.abs(np.diff(exact, axis=1)).max()
    jump_blended = np.abs(np.diff(blended, axis=1)).max()
    assert jump_exact == c > 100
    allowed = c / b + c / s + 2
    assert jump_blended <= allowed, (jump_blended, allowed)
    # Columns too.
    assert np.abs(np.diff(blended, axis=0)).max() <= allowed


def test_splat_masks_stay_exact_with_blending(uplift_island, tmp_path):
    a = export(uplift_island, "png", tmp_path / "a", "i", texture_size=256, heightmap_size=33, texture_blend=0.0)
    b = export(uplift_island, "png", tmp_path / "b", "i", texture_size=256, heightmap_size=33, texture_blend=5.0)
    names = {p.name: p for p in a}
    for p in b:
        if ".masks" in p.name or ".water" in p.name:
            assert p.read_bytes() == names[p.name].read_bytes()
    total = sum(np.asarray(Image.open(p)).astype(np.int64).sum(axis=2) for p in b if ".masks" in p.name)
    assert (total == 255).all()


def test_blend_scales_with_the_texture_size():
    assert blend_width(2048, 3.0) == 3.0
    assert blend_width(4096, 3.0) == 6.0
    assert blend_width(512, 4.0) == 1.0
