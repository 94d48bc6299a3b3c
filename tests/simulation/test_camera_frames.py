"""The simulator's camera: frames per tour as image events and images/, category looks varying by building."""

from __future__ import annotations

import numpy as np
from PIL import Image

from mapping.config import SimulationConfig
from mapping.io.tour_log import read_tour
from mapping.simulation.camera import room_styles
from mapping.simulation.generated_floor import generated_floor
from mapping.simulation.simulator import simulate_tour


def _tour(images: bool):  # type: ignore[no-untyped-def]
    cfg = SimulationConfig(tour_rooms=1, images=images, image_rate_hz=0.5)
    return simulate_tour(generated_floor(seed=1), config=cfg, rng=np.random.default_rng(1))


def test_tour_with_images_writes_frames_the_reader_accepts(tmp_path):
    tour = _tour(True)
    frames = [e for e in tour.events if e.type == "image"]
    assert len(frames) == int(tour.duration * 0.5) + 1 == len(tour.images)
    assert [e.file for e in frames] == sorted(tour.images)
    out = tour.write(tmp_path / "t")
    events = list(read_tour(out, decode_images=True))
    assert sum(e.type == "image" for e in events) == len(frames)
    with Image.open(out / frames[0].file) as im:
        assert im.size == (80, 60) and im.mode == "RGB"
    # The other sensors draw from their own generators: turning images on changes nothing else.
    plain = _tour(False)
    assert [e.to_record() for e in tour.events if e.type != "image"] == [e.to_record() for e in plain.events]
    assert not plain.images


def test_frames_are_deterministic_and_differ_between_buildings():
    a, b = _tour(True), _tour(True)
    assert all(np.array_equal(a.images[k], b.images[k]) for k in a.images)
    f1, f2 = generated_floor(seed=1), generated_floor(seed=2)
    s1 = {r.category: s for r, s in zip(f1.rooms, room_styles(f1))}
    s2 = {r.category: s for r, s in zip(f2.rooms, room_styles(f2))}
    shared = set(s1) & set(s2)
    assert shared
    # Same category, another building: another period and colour (a classifier cannot memorise them).
    for cat in shared:
        assert s1[cat].period != s2[cat].period and s1[cat].wall != s2[cat].wall

