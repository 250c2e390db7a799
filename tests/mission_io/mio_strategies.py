"""Hypothesis strategies for random missions (shared by the round-trip and third-party tests)."""

from hypothesis import strategies as st

from mission_io.items import Autopilot, MissionItem, MissionType
from mission_io.mission import HomePosition, VehicleMission, build_items, renumber
from mission_io.plan_json import fence_item

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
# altitudes: within float32's 1 mm resolution (MAVLink carries z as float32)
alt = st.floats(min_value=-5000.0, max_value=5000.0, allow_nan=False, allow_infinity=False)
param = st.one_of(finite, st.just(float("nan")))
lat_e7 = st.integers(min_value=-900_000_000, max_value=900_000_000)
lon_e7 = st.integers(min_value=-1_800_000_000, max_value=1_800_000_000)


@st.composite
def mission_items(draw):
    cmd = draw(st.sampled_from([16, 17, 20, 21, 22, 178, 177, 19, 201]))
    frame = draw(st.sampled_from([0, 3, 2, 10]))
    # frame 2 (MISSION): param5/6 are plain values, which readers carry as float32: |v| < 2^24
    xs = st.integers(-(2**24), 2**24) if frame == 2 else lat_e7
    ys = st.integers(-(2**24), 2**24) if frame == 2 else lon_e7
    return MissionItem(seq=0, frame=frame, command=cmd, autocontinue=draw(st.sampled_from([0, 1])),
                       param1=draw(param), param2=draw(param), param3=draw(param), param4=draw(param),
                       x=draw(xs), y=draw(ys), z=draw(alt))


@st.composite
def missions(draw):
    flavour = draw(st.sampled_from([Autopilot.PX4, Autopilot.ARDUPILOTMEGA, Autopilot.GENERIC]))
    home = HomePosition(lat_deg=draw(st.floats(-89.9, 89.9)), lon_deg=draw(st.floats(-179.9, 179.9)),
                        alt_amsl_m=draw(st.floats(-400.0, 8000.0)))
    body = draw(st.lists(mission_items(), max_size=12))
    fence = [fence_item(draw(st.sampled_from([5003, 5004])), draw(lat_e7) / 1e7, draw(lon_e7) / 1e7,
                        param1=draw(st.floats(0.5, 5e4))) for _ in range(draw(st.integers(0, 3)))]
    rally = [MissionItem(seq=0, frame=3, command=5100, autocontinue=0, x=draw(lat_e7), y=draw(lon_e7), z=draw(alt),
                         mission_type=2) for _ in range(draw(st.integers(0, 2)))]
    return VehicleMission(
        sysid=draw(st.integers(1, 255)), flavour=flavour, home=home, items=build_items(body, flavour, home),
        fence_items=renumber(fence, MissionType.FENCE), rally_items=renumber(rally, MissionType.RALLY),
        cruise_speed_mps=draw(st.floats(0.1, 40.0)), hover_speed_mps=draw(st.floats(0.1, 40.0)),
        vehicle_type=draw(st.sampled_from([1, 2, 13])),
    )
