"""The storage model (mission_io.storage) on the values measured on ArduCopter SITL
(mavlink-live.md) and on the shipped rigs (tests/conformance/real_facts.json, probe
``storage.items``: ArduCopter and PX4), both directions of the comparison, the notes, and the
mock's independent models (sitl_mock.ap_storage, sitl_mock.px4_storage) held against it.  No
network."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission_io.items import MissionItem
from mission_io.storage import held_mismatch, storage_notes, stored_form
from sitl_mock.ap_storage import ap_stored
from sitl_mock.px4_storage import px4_stored
from tests.conformance.framework import load_facts

AP, PX4 = 3, 12
LAT, LON = 473977418, 85455939
NAN = math.nan


def wp(seq=1, **kw) -> MissionItem:
    base = dict(seq=seq, frame=3, command=16, x=LAT + seq, y=LON - seq, z=20.0)
    return MissionItem(**{**base, **kw})


# (sent item, what ArduCopter hands back), straight from mavlink-live.md
MEASURED = [
    (wp(z=19.851), wp(z=19.85)),
    (wp(z=12.6449), wp(z=12.64)),
    (wp(z=-0.148), wp(z=-0.14)),
    (wp(frame=0, z=612.3456), wp(frame=0, z=612.34)),
    (wp(param1=2.5, param2=3.0, param3=1.5, param4=90.0), wp(param1=2.0)),
    (wp(param1=NAN, param4=NAN), wp()),
    (MissionItem(seq=1, frame=3, command=22, param4=NAN, x=LAT, y=LON, z=15.0),
     MissionItem(seq=1, frame=3, command=22, x=LAT, y=LON, z=15.0)),
    (MissionItem(seq=5, frame=3, command=21, param4=NAN, x=LAT, y=LON), MissionItem(seq=5, frame=3, command=21,
                                                                                      param4=1.0, x=LAT, y=LON)),
    (MissionItem(seq=2, frame=2, command=178, param1=1.0, param2=6.1, param3=-1.0),
     MissionItem(seq=2, frame=0, command=178, param1=1.0, param2=6.1, param3=-1.0)),
    (MissionItem(seq=0, frame=0, command=5004, param1=25.0, x=LAT, y=LON, mission_type=1),
     # autocontinue reads back 0 (the fence.polygons probe, tests/conformance/real_facts.json)
     MissionItem(seq=0, frame=0, command=5004, param1=25.0, x=LAT, y=LON, autocontinue=0, mission_type=1)),
    (MissionItem(seq=0, frame=3, command=5100, x=LAT, y=LON, z=15.55, mission_type=2),
     MissionItem(seq=0, frame=3, command=5100, x=LAT, y=LON, z=15.0, mission_type=2)),
]


def _same(a: MissionItem, b: MissionItem) -> bool:
    return a.same_as(b, xy_tol_e7=0, z_tol_m=1e-4, param_tol=1e-6)  # z: float32 on the wire


@pytest.mark.parametrize("sent, back", MEASURED)
def test_both_models_give_what_arducopter_measured(sent, back):
    assert _same(stored_form(sent, AP), back), stored_form(sent, AP)
    assert _same(ap_stored(sent), back), ap_stored(sent)
    assert held_mismatch(sent, back, AP) is None


def _facts_rows():
    """(flavour, mission type, name, sent, held) of every item the rigs were probed with."""
    from tests.conformance.probes_storage import _item

    rows = []
    for flavour, obs in load_facts().get("probes", {}).get("storage.items", {}).items():
        for name, mt in (("mission", 0), ("fence", 1), ("rally", 2)):
            for k, e in enumerate(obs[name]["items"]):
                if e["sent"] is not None:
                    rows.append(pytest.param(flavour, _item(e["sent"], k, mt), _item(e["held"], k, mt),
                                             id=f"{flavour}-{name}-{e['item']}"))
    return rows


@pytest.mark.parametrize("flavour, sent, held", _facts_rows())
def test_both_models_give_what_the_rigs_held(flavour, sent, held):
    """Every item of the recorded probe: the client model predicts the real autopilot (what
    ``upload`` verifies against), and the mock's model holds the same (finding 1 of issue 20:
    NAV_LAND param4 0 -> 1 on ArduCopter; PX4 wraps yaw and drops a few params)."""
    ap = 3 if flavour == "ardupilot" else 12
    assert held_mismatch(sent, held, ap, home_at_seq0=ap == 3) is None
    mock = ap_stored(sent) if ap == 3 else px4_stored(sent)
    assert held_mismatch(sent, mock, ap, home_at_seq0=ap == 3) is None
    assert _same(replace(mock, frame={5: 0, 6: 3, 11: 10}.get(mock.frame, mock.frame)),
                 replace(held, frame={5: 0, 6: 3, 11: 10}.get(held.frame, held.frame))), (mock, held)


def test_the_facts_cover_every_kind_export_writes():
    rows = _facts_rows()
    assert rows, "tests/conformance/real_facts.json has no storage.items facts"
    kinds = {(r.values[0], r.values[1].mission_type, r.values[1].command) for r in rows}
    for flavour in ("ardupilot", "px4"):
        for mt, cmd in ((0, 16), (0, 17), (0, 20), (0, 21), (0, 22), (0, 178), (1, 5004), (2, 5100)):
            assert (flavour, mt, cmd) in kinds, (flavour, mt, cmd)


def test_a_real_difference_is_never_ok():
    sent = wp(z=19.851, param1=2.0, param2=3.0)
    held = stored_form(sent, AP)
    assert held_mismatch(sent, held, AP) is None
    assert "z 19.83" in held_mismatch(sent, replace(held, z=held.z - 0.02), AP)  # 2 cm: beyond the 1-cm step
    assert "z 19.87" in held_mismatch(sent, replace(held, z=held.z + 0.02), AP)
    assert "position" in held_mismatch(sent, replace(held, x=held.x + 2), AP)  # another coordinate
    assert "command" in held_mismatch(sent, replace(held, command=17), AP)  # another command
    assert "param1 3" in held_mismatch(sent, replace(held, param1=3.0), AP)  # whole-second hold: exact
    assert "frame" in held_mismatch(sent, replace(held, frame=0), AP)
    rally = MissionItem(seq=0, frame=3, command=5100, x=LAT, y=LON, z=15.55, mission_type=2)
    assert "z 16" in held_mismatch(rally, replace(rally, z=16.0), AP)  # whole metres: exact
    fence = MissionItem(seq=0, frame=0, command=5004, param1=25.0, x=LAT, y=LON, mission_type=1)
    assert "param1 24" in held_mismatch(fence, replace(fence, param1=24.0), AP)
    # PX4 keeps the acceptance radius and the altitude: losing either there is a real difference
    assert "param2 0" in held_mismatch(sent, replace(sent, param2=0.0), PX4)
    assert "z 19.84" in held_mismatch(sent, replace(sent, z=19.84), PX4)
    assert held_mismatch(wp(param4=-90.0), wp(param4=270.0), PX4) is None  # the same heading
    assert "param4 90" in held_mismatch(wp(param4=-90.0), wp(param4=90.0), PX4)


def test_within_one_centimetre_step_is_the_storage_precision():
    sent = wp(z=19.851)
    assert held_mismatch(sent, wp(z=19.84), AP) is None  # float32 -> integer cm may land either side
    assert held_mismatch(sent, wp(z=19.83), AP) is not None


def test_notes_once_per_kind_with_counts():
    items = [MissionItem(seq=0, frame=0, command=16, x=LAT, y=LON, z=488.123)]  # home row: not noted
    items += [wp(seq=k, z=20.0 + k, param2=2.5, param4=0.0) for k in range(1, 11)]
    items += [wp(seq=11, param1=2.5, z=19.851)]
    items += [MissionItem(seq=12, frame=2, command=178, param1=1.0, param2=6.0, param3=-1.0)]
    notes = storage_notes(items, AP, home_at_seq0=True)
    by = {n.kind: n for n in notes}
    assert set(by) == {"NAV_WAYPOINT.param1", "NAV_WAYPOINT.param2", "mission.z"}
    assert by["NAV_WAYPOINT.param2"].n_items == 10
    assert str(by["NAV_WAYPOINT.param2"]).startswith(
        "ArduCopter does not keep the acceptance radius (param2) of NAV_WAYPOINT: WPNAV_RADIUS applies (10 items")
    assert by["NAV_WAYPOINT.param1"].n_items == 1 and "2.5 -> 2" in by["NAV_WAYPOINT.param1"].example
    assert by["mission.z"].n_items == 1 and "19.851 -> 19.85" in by["mission.z"].example
    assert storage_notes(items, PX4) == ()
    px4 = storage_notes([wp(param3=2.0, param4=-90.0)], PX4)
    assert [n.kind for n in px4] == ["PX4.NAV_WAYPOINT.param3"] and "PX4 does not keep the pass radius" in str(px4[0])
    yaw = storage_notes([wp(param4=90.0), wp(seq=2, param3=4.0)], AP)
    assert {n.kind for n in yaw} == {"NAV_WAYPOINT.param3", "NAV_WAYPOINT.param4"}
    assert any("WP_YAW_BEHAVIOR applies" in str(n) for n in yaw)


_finite = st.floats(min_value=-1000.0, max_value=1000.0, allow_nan=False)
_param = st.one_of(_finite, st.just(NAN))


@st.composite
def items(draw):
    mt = draw(st.sampled_from([0, 0, 0, 1, 2]))
    cmd = {0: draw(st.sampled_from([16, 16, 21, 22, 178, 20, 17])), 1: draw(st.sampled_from([5003, 5004, 5001])),
           2: 5100}[mt]
    return MissionItem(seq=draw(st.integers(1, 50)), frame=draw(st.sampled_from([0, 2, 3, 5, 6, 10])), command=cmd,
                       param1=draw(_param), param2=draw(_param), param3=draw(_param), param4=draw(_param),
                       x=draw(st.integers(-900_000_000, 900_000_000)), y=draw(st.integers(-1_800_000_000, 1_800_000_000)),
                       z=draw(_finite), mission_type=mt)


@settings(max_examples=400, deadline=None)
@given(items())
def test_the_mock_and_the_client_model_agree_exactly(it):
    """Two implementations (integer storage in the mock, an outcome table in the client) of one set
    of facts: they must agree to float32 precision on every item, not just within the tolerance."""
    mock, client = ap_stored(it), stored_form(it, AP)
    assert held_mismatch(it, mock, AP) is None
    assert abs(mock.z - client.z) < 1e-4 * max(1.0, abs(client.z))
    assert (mock.command, mock.x, mock.y, mock.mission_type) == (client.command, client.x, client.y,
                                                                 client.mission_type)
    assert {5: 0, 6: 3}.get(mock.frame, mock.frame) == client.frame
    for a, b in zip(mock.params, client.params):
        assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=1e-6, abs=1e-6)


@settings(max_examples=300, deadline=None)
@given(items())
def test_the_px4_mock_and_the_client_model_agree(it):
    mock, client = px4_stored(it), stored_form(it, PX4)
    assert held_mismatch(it, mock, PX4) is None
    for k, (a, b) in enumerate(zip(mock.params, client.params)):
        if k == 3 and it.command in (16, 17, 21, 22) and math.isfinite(a) and math.isfinite(b):
            # a yaw in [0, 360): -1.9e-13 deg is 0 in the mock's float32 radians, 359.99999999999983 in
            # the model's float64 degrees: the same heading (found by this test)
            d = abs(a - b) % 360.0
            assert min(d, 360.0 - d) <= 1e-4, (a, b)
            continue
        assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=1e-5, abs=1e-4)
