"""Faults injected on demand into one mock vehicle's links and protocol handling.

All fields may be changed at run time from any thread (plain attribute writes; the fleet loop
reads them on every packet).  Mission-protocol failure modes follow QGroundControl's MockLink
(``MockLinkMissionItemHandler::FailureMode_t``).

Loss, duplication and reordering are a stress model, not a measured one: mavlink-live.md has no
figures for how often real telemetry radios or Wi-Fi links drop, repeat or reorder MAVLink packets,
so each is an independent per-packet probability drawn from the vehicle's seeded generator
(``MockFleet(seed=...)``), and a run repeats exactly only when the packets arrive in the same
order.  UDP itself may drop, duplicate and reorder datagrams (RFC 768 promises none of it), which
is what these switches exercise.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from enum import Enum

from gcs_planner.clock import REAL_CLOCK, Clock


class MissionFailure(Enum):
    """Mission-protocol failure modes (QGC MockLink names in comments); ``seq`` picks the item."""

    READ_REQUEST_LIST_NO_RESPONSE = "read_request_list_no_response"  # FailReadRequestListNoResponse
    READ_REQUEST_NO_RESPONSE = "read_request_no_response"  # FailReadRequest0/1NoResponse
    READ_REQUEST_WRONG_SEQUENCE = "read_request_wrong_sequence"  # FailReadRequest0/1IncorrectSequence
    READ_REQUEST_ERROR_ACK = "read_request_error_ack"  # FailReadRequest0/1ErrorAck
    WRITE_COUNT_NO_RESPONSE = "write_count_no_response"  # FailWriteMissionCountNoResponse
    WRITE_COUNT_FIRST_NO_RESPONSE = "write_count_first_no_response"  # FailWriteMissionCountFirstResponse
    WRITE_REQUEST_NO_RESPONSE = "write_request_no_response"  # FailWriteRequest1NoResponse
    WRITE_REQUEST_WRONG_SEQUENCE = "write_request_wrong_sequence"  # FailWriteRequest0/1IncorrectSequence
    WRITE_REQUEST_ERROR_ACK = "write_request_error_ack"  # FailWriteRequest0/1ErrorAck
    WRITE_FINAL_ACK_NO_RESPONSE = "write_final_ack_no_response"  # FailWriteFinalAckNoResponse
    WRITE_FINAL_ACK_ERROR_ACK = "write_final_ack_error_ack"  # FailWriteFinalAckErrorAck
    WRITE_FINAL_ACK_MISSING_REQUESTS = "write_final_ack_missing_requests"  # FailWriteFinalAckMissingRequests


@dataclass(frozen=True, slots=True, kw_only=True)
class ItemRejection:
    seq: int  # item sequence number to reject
    mission_type: int  # MAV_MISSION_TYPE
    result: int  # MAV_MISSION_RESULT sent in the MISSION_ACK


class Faults:
    """Run-time fault switches for one vehicle.

    ``loss_in`` / ``loss_out``: probability [0, 1] of dropping a packet received / sent;
    ``dup_in`` / ``dup_out``: probability of handling / sending a packet twice;
    ``reorder_in`` / ``reorder_out``: probability that a packet received / sent is held back by a
    uniform random delay in (0, ``reorder_hold_s``] [s] (default 0.02), so the packets behind it
    overtake it (a held duplicate may arrive after its twin's successors too);
    ``latency_s``: one-way delay added to both directions [s];
    ``outage(seconds)``: drop everything both ways for that long;
    ``reject_item(seq, mission_type, result)``: answer that uploaded item with an error MISSION_ACK;
    ``refuse_arm``: every arm command is refused (COMMAND_ACK FAILED + STATUSTEXT);
    ``mission_failure`` + ``mission_failure_seq``: a :class:`MissionFailure` mode;
    ``mission_failure_type``: restrict it to one mission type (None: all types).
    """

    def __init__(self, clock: Clock = REAL_CLOCK) -> None:
        self.clock = clock  # the fleet's: outages, latency and reorder holds are in its seconds
        self.loss_in: float = 0.0
        self.loss_out: float = 0.0
        self.dup_in: float = 0.0
        self.dup_out: float = 0.0
        self.reorder_in: float = 0.0
        self.reorder_out: float = 0.0
        self.reorder_hold_s: float = 0.02
        self.latency_s: float = 0.0
        self.refuse_arm: bool = False
        self.mission_failure: MissionFailure | None = None
        self.mission_failure_seq: int = 0
        self.mission_failure_type: int | None = None
        self._outage_until: float = 0.0
        self._rejections: dict[tuple[int, int], ItemRejection] = {}
        self._lock = threading.Lock()

    # -- link ---------------------------------------------------------------------------------
    def outage(self, seconds: float) -> None:
        """Drop every packet in both directions for ``seconds`` from now (the fleet's clock)."""
        self._outage_until = self.clock.now_s() + max(0.0, float(seconds))

    def in_outage(self, now: float | None = None) -> bool:
        return (self.clock.now_s() if now is None else now) < self._outage_until

    def set_link(self, *, loss: float = 0.0, dup: float = 0.0, reorder: float = 0.0,
                 hold_s: float = 0.02) -> None:
        """The same loss / duplication / reorder probability in both directions (``hold_s``: the
        longest a reordered packet is held back [s])."""
        for name, v in (("loss", loss), ("dup", dup), ("reorder", reorder)):
            if not 0.0 <= float(v) <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {v!r}")
        if not float(hold_s) > 0:
            raise ValueError(f"hold_s must be > 0, got {hold_s!r}")
        self.loss_in = self.loss_out = float(loss)
        self.dup_in = self.dup_out = float(dup)
        self.reorder_hold_s = float(hold_s)
        self.reorder_in = self.reorder_out = float(reorder)

    def hold_s(self, p: float, rng) -> float:
        """Extra delay [s] for one packet: 0, or with probability ``p`` uniform in (0, reorder_hold_s]."""
        if p > 0 and rng.random() < p:
            return float(self.reorder_hold_s) * (1.0 - rng.random())
        return 0.0

    # -- mission --------------------------------------------------------------------------------
    def reject_item(self, seq: int, mission_type: int = 0, result: int = 5) -> None:
        """Answer uploaded item ``seq`` of ``mission_type`` with MISSION_ACK ``result``
        (default 5 = MAV_MISSION_INVALID)."""
        with self._lock:
            self._rejections[(int(mission_type), int(seq))] = ItemRejection(
                seq=int(seq), mission_type=int(mission_type), result=int(result))

    def clear_rejections(self) -> None:
        with self._lock:
            self._rejections.clear()

    def rejection_for(self, seq: int, mission_type: int) -> ItemRejection | None:
        with self._lock:
            return self._rejections.get((int(mission_type), int(seq)))

    def mission_mode_active(self, mode: MissionFailure, mission_type: int) -> bool:
        return self.mission_failure is mode and (
            self.mission_failure_type is None or self.mission_failure_type == mission_type)

    def set_mission_failure(self, mode: MissionFailure | None, seq: int = 0,
                            mission_type: int | None = None) -> None:
        self.mission_failure_seq = int(seq)
        self.mission_failure_type = mission_type
        self.mission_failure = mode

    def clear(self) -> None:
        """Back to a perfect link and a well-behaved vehicle."""
        self.loss_in = self.loss_out = self.dup_in = self.dup_out = self.latency_s = 0.0
        self.reorder_in = self.reorder_out = 0.0
        self.reorder_hold_s = 0.02
        self.refuse_arm = False
        self.mission_failure = None
        self._outage_until = 0.0
        self.clear_rejections()
