import mujoco
import numpy as np
import pytest

from sgoce_dist.sim.environment import (
    Circle,
    Environment,
    OdourSource,
    Polygon,
    RoughTerrain,
    box,
    polygon,
    triangle,
    walls,
)
from sgoce_dist.sim.evaluate import SimConfig, _start, compiled
from sgoce_dist.sim.sensing import (
    CHANNEL_INDEX,
    CHANNELS,
    Frame,
    channels,
    collided,
    obstacle_contacts,
)


def test_odour_inverse_square():
    env = Environment(sources=(OdourSource(0.0, 0.0, 1.0),))
    d = np.array([1.0, 2.0, 4.0])
    pts = np.stack([d, np.zeros(3)], axis=1)
    val = env.odour(pts, ref_distance=0.3)
    np.testing.assert_allclose(val, 0.09 / d**2)
    assert env.odour(np.array([[0.01, 0.0]]), 0.3)[0] == 1.0  # clamped near the source


def test_rough_terrain_seeded():
    a, b, c = RoughTerrain(1).heights(), RoughTerrain(1).heights(), RoughTerrain(2).heights()
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.min() == 0.0 and a.max() == 1.0
    m1 = compiled(Environment(terrain=RoughTerrain(1)), SimConfig().body)[0]
    m1b = compiled(Environment(terrain=RoughTerrain(1), name="again"), SimConfig().body)[0]
    m2 = compiled(Environment(terrain=RoughTerrain(2)), SimConfig().body)[0]
    np.testing.assert_array_equal(m1.hfield_data, m1b.hfield_data)
    assert not np.array_equal(m1.hfield_data, m2.hfield_data)


def test_shapes_inside():
    env = Environment(obstacles=(Circle(1, 0, 0.2), box(0, 2, 1.0, 0.2), triangle(-2, 0, 0.3),
                                 *walls(3, 3)))
    pts = np.array([[1.1, 0], [0.4, 2.05], [-2, 0], [0, 0], [0, 3.02], [1.3, 0]])
    np.testing.assert_array_equal(env.inside_obstacle(pts), [1, 1, 1, 0, 1, 0])
    with pytest.raises(ValueError):
        Polygon(((0, 0), (0, 1), (1, 0)))  # clockwise
    m = compiled(env, SimConfig().body)[0]
    assert m.ngeom > 10


def _frame(env: Environment):
    cfg = SimConfig()
    model, lay = compiled(env, cfg.body)
    d = _start(model, env, cfg.body)
    sd = d.sensordata[None].copy()
    fr = Frame(sd, lay, cfg.body, cfg.contact_threshold, cfg.leg_up_height)
    out = np.zeros((1, len(CHANNELS)))
    channels(fr, env, np.array([0.25, 0.75]), cfg.odour_ref, out)
    return fr, out[0]


def test_antenna_contact():
    # The left antenna tip is at about (0.36, 0.05): a post there touches it only.
    _, free = _frame(Environment(obstacles=(Circle(3.0, 3.0, 0.1),)))
    assert free[CHANNEL_INDEX["antenna.left"]] == 0 and free[CHANNEL_INDEX["antenna.right"]] == 0
    fr, ch = _frame(Environment(obstacles=(Circle(0.37, 0.07, 0.03),)))
    assert ch[CHANNEL_INDEX["antenna.left"]] == 1 and ch[CHANNEL_INDEX["antenna.right"]] == 0
    assert not collided(fr, Environment(obstacles=(Circle(0.37, 0.07, 0.03),)))[0]
    fr, ch = _frame(Environment(obstacles=(box(0.4, 0.0, 0.2, 1.0),)))
    assert ch[CHANNEL_INDEX["antenna.left"]] == 1 and ch[CHANNEL_INDEX["antenna.right"]] == 1
    assert collided(fr, Environment(obstacles=(box(0.25, 0.0, 0.1, 0.1),)))[0]


def test_collision_margin_inflates_the_torso_outline():
    """A post 3 cm beside the torso's left flank (the flank at y = 0.08 m, the post's
    edge at 0.11): no collision at a margin of 2 cm, a collision at 4 cm; the antenna
    channels do not change."""
    env = Environment(obstacles=(Circle(0.0, 0.13, 0.02),))
    cfg = SimConfig()
    model, lay = compiled(env, cfg.body)
    sd = _start(model, env, cfg.body).sensordata[None].copy()
    hits = []
    for m in (0.0, 0.02, 0.04):
        fr = Frame(sd, lay, cfg.body, cfg.contact_threshold, cfg.leg_up_height, m)
        ant, col = obstacle_contacts(fr, env)
        assert not ant.any()
        hits.append(bool(col[0]) and bool(collided(fr, env)[0]))
    assert hits == [False, False, True]


def test_obstacle_contacts_are_the_antenna_channels_and_the_collisions():
    """One test of all points gives what channels' antenna columns and collided give
    apart, on random poses among circles, a triangle, a concave notch and walls."""
    env = Environment(obstacles=(Circle(0.3, 0.2, 0.15), Circle(-0.4, -0.3, 0.2),
                                 triangle(0.5, -0.5, 0.3, 0.4),
                                 *polygon([(-0.8, 0.3), (-0.2, 0.3), (-0.2, 0.9), (-0.5, 0.5),
                                           (-0.8, 0.9)]), *walls(1.0, 1.0)))
    cfg = SimConfig()
    model, lay = compiled(env, cfg.body)
    rng = np.random.Generator(np.random.PCG64(5))
    sd = rng.uniform(-1.1, 1.1, size=(400, model.nsensordata))
    fr = Frame(sd, lay, cfg.body, cfg.contact_threshold, cfg.leg_up_height)
    ant, col = obstacle_contacts(fr, env)
    out = np.zeros((len(sd), len(CHANNELS)))
    channels(fr, env, np.zeros(2), cfg.odour_ref, out)
    np.testing.assert_array_equal(ant, out[:, 14:16].astype(bool))
    np.testing.assert_array_equal(col, collided(fr, env))
    assert 0 < ant.mean() < 1 and 0 < col.mean() < 1   # both outcomes occur
    channels(fr, env, np.zeros(2), cfg.odour_ref, out, ant)
    np.testing.assert_array_equal(ant, out[:, 14:16].astype(bool))


def test_channels_normalised():
    _, ch = _frame(Environment(sources=(OdourSource(2.0, 1.0),)))
    assert np.all((ch >= 0) & (ch <= 1))
    np.testing.assert_allclose(ch[CHANNEL_INDEX["angle.L1"]], 0.5, atol=1e-6)
    assert ch[CHANNEL_INDEX["odour.left"]] > ch[CHANNEL_INDEX["odour.right"]] > 0
    assert ch[CHANNEL_INDEX["command.0"]] == 0.25 and ch[CHANNEL_INDEX["command.1"]] == 0.75
    assert mujoco.mj_version() > 0


def _inside_simple(poly: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Independent reference: even-odd ray casting."""
    x, y = pts[:, 0:1], pts[:, 1:2]
    a, b = poly, np.roll(poly, -1, axis=0)
    crosses = ((a[:, 1] > y) != (b[:, 1] > y)) & (
        x < (b[:, 0] - a[:, 0]) * (y - a[:, 1]) / (b[:, 1] - a[:, 1] + 1e-300) + a[:, 0])
    return crosses.sum(axis=1) % 2 == 1


@pytest.mark.parametrize("verts", [
    [(0, 0), (2, 0), (2, 2), (1, 0.5), (0, 2)],                      # a notch (M shape)
    [(0, 0), (3, 0), (3, 1), (1, 1), (1, 3), (0, 3)],                # an L, sharp inner corner
    [(0, 3), (1, 3), (1, 1), (3, 1), (3, 0), (0, 0)],                # the same L, clockwise
    [(0, 0), (1, 0), (1, 1), (0, 1)],                                # convex: kept whole
    [(0.8, -0.45), (1.2, -0.45), (1.2, 0.45), (0.8, 0.45), (0.8, 0.15), (1.0, 0.0),
     (0.8, -0.15)],                          # a notch with collinear vertices on its side
    [(0, 0), (1, 0), (2, 0), (2, 2), (1, 1), (0, 2)],                # a vertex on an edge
])
def test_any_simple_polygon_becomes_convex_pieces_with_the_same_footprint(verts):
    from sgoce_dist.sim.environment import _signed_area, polygon

    pieces = polygon(verts)
    v = np.asarray(verts, float)
    assert sum(_signed_area(np.asarray(p.vertices)) for p in pieces) == pytest.approx(
        abs(_signed_area(v)))
    rng = np.random.Generator(np.random.PCG64(7))
    pts = rng.uniform(-0.5, 3.5, (4000, 2))
    env = Environment(obstacles=pieces)
    np.testing.assert_array_equal(env.inside_obstacle(pts), _inside_simple(v, pts))
    if len(verts) == 4:
        assert len(pieces) == 1


def test_self_intersecting_polygon_is_refused():
    from sgoce_dist.sim.environment import polygon

    with pytest.raises(ValueError, match="self-intersecting"):
        polygon([(0, 0), (2, 2), (2, 0), (0, 2)])


def test_arena_tables_hold_every_shape():
    from sgoce_dist.sim.runner import plan_from_evaluator

    plan = plan_from_evaluator({"fitness": "obstacle", "environments": [
        {"name": "a", "source": [2, 0], "circles": [[1, 0.5, 0.2]],
         "boxes": [[1, -0.5, 0.4, 0.2, 0.3]], "triangles": [[1.5, 0, 0.2]],
         "polygons": [[[0, 1], [1, 1], [1, 1.5], [0.5, 1.2], [0, 1.5]]], "walls": [3, 3]}]})
    env = plan.envs[0]
    assert env.name == "a" and env.sources[0].x == 2.0
    assert env.inside_obstacle(np.array([[1.0, 0.5], [1.0, -0.5], [1.5, 0.0], [0.2, 1.3],
                                         [0.5, 1.4], [0.0, 0.0]])).tolist() == [
        True, True, True, True, False, False]
    assert len(env.obstacles) == 1 + 1 + 1 + 3 + 4  # the notched pentagon in 3 triangles
    with pytest.raises(Exception, match="unknown key"):
        plan_from_evaluator({"fitness": "obstacle", "environments": [{"circle": [[0, 0, 1]]}]})


def test_random_star_shaped_polygons_keep_their_footprint():
    """Property: star-shaped polygons (jittered angles round the origin, random radii:
    simple by construction, mostly concave, some with a straight run) cut into convex pieces whose
    union is the polygon, by area and by an independent even-odd point test."""
    from sgoce_dist.sim.environment import _signed_area, polygon

    rng = np.random.Generator(np.random.PCG64(11))
    pts = rng.uniform(-1.2, 1.2, (3000, 2))
    for trial in range(40):
        n = int(rng.integers(4, 12))
        ang = (np.arange(n) + rng.uniform(0, 0.9, n)) * 2 * np.pi / n   # round the origin
        r = rng.uniform(0.3, 1.0, n)
        v = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
        if trial % 4 == 0:          # a straight run: one more vertex halfway along an edge
            v = np.insert(v, 1, (v[0] + v[1]) / 2, axis=0)
        if abs(_signed_area(v)) < 1e-3:
            continue
        pieces = polygon([tuple(p) for p in v])
        assert sum(_signed_area(np.asarray(p.vertices)) for p in pieces) == pytest.approx(
            abs(_signed_area(v)))
        env = Environment(obstacles=pieces)
        inside = env.inside_obstacle(pts)
        ref = _inside_simple(v, pts)
        assert np.mean(inside != ref) < 1e-3, trial   # only points on an edge may differ
