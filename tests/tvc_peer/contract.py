"""What the simulator must do with the frames it receives, as the interface contract says.

Feeding a `SimRxModel` every frame the peer sent, in order, gives the receive counters the
simulator's summary.json must show and the command that must hold in each cycle. It is an
independent model of the contract, used to compute expectations; it never looks at the
simulator's output.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

from .e2e import ContractReceiver, E2EProfile

SYNC_ID = 0x080
TVC_CMD_ID = 0x100
FAULT_CMD_ID = 0x1E0
VEHICLE_CMD_ID = 0x101  # TVC_VEHICLE_CMD: E2E as TVC_CMD, its own counter
DEMAND_IDS = (0x110, 0x111, 0x112, 0x113)  # EMA*_DEMAND (ema_controller), EMA*_VOLTAGE (drive_voltage)
RX_COUNTERS = ("frames", "sync", "cmd_accepted", "bad_crc", "bad_counter", "unknown_id", "bad_dlc", "fault_cmds",
               "demand_accepted", "vehicle_cmd_accepted", "vehicle_cmd_e2e_errors")


def sim_sent_ids(db) -> frozenset:
    """Identifiers of the messages the simulator sends (sender SIM in the DBC): its telemetry,
    including the TVC_LOOP and VEH_* frames that only some runs carry."""
    return frozenset(m.frame_id for m in db.messages if "SIM" in (m.senders or ()))


class UndefinedByContract(ValueError):
    """The frame's handling is not defined by the contract; a test should not send it."""


@dataclass
class SimRxModel:
    db: object  # cantools database of the shipped DBC
    counts: Dict[str, int] = field(default_factory=lambda: {k: 0 for k in RX_COUNTERS})
    command: Optional[Tuple[float, float]] = None  # (pitch_deg, yaw_deg) of the last accepted TVC_CMD
    cycle_commands: List[Optional[Tuple[float, float]]] = field(default_factory=list)
    # True: a frame with the ID of one of the SIM's own messages (sender SIM in the DBC) counts
    # as unknown_id whatever its length, as protocol.md says of "the SIM's own telemetry IDs
    # coming back" (for a peer that sends any ID, e.g. a fuzzing flood). False: such a frame
    # raises UndefinedByContract (for tests that must never send one).
    own_ids_unknown: bool = False

    def __post_init__(self):
        self._cmd = self.db.get_message_by_frame_id(TVC_CMD_ID)
        self._cmd_e2e = E2EProfile.from_message(self._cmd)
        self._receiver = ContractReceiver(self._cmd_e2e.counter_modulus, max_delta=2)
        self._sync_len = self.db.get_message_by_frame_id(SYNC_ID).length
        self._known = {m.frame_id: m for m in self.db.messages}
        self._own = sim_sent_ids(self.db) if self.own_ids_unknown else frozenset()
        # Each board's demand has its own E2E receiver, like TVC_CMD's.
        self._demand = {i: (E2EProfile.from_message(self._known[i]),
                            ContractReceiver(E2EProfile.from_message(self._known[i]).counter_modulus, max_delta=2))
                        for i in DEMAND_IDS if i in self._known}
        self._vehicle = None
        if VEHICLE_CMD_ID in self._known:
            profile = E2EProfile.from_message(self._known[VEHICLE_CMD_ID])
            self._vehicle = (profile, ContractReceiver(profile.counter_modulus, max_delta=2))

    def feed(self, arbitration_id: int, data: bytes, is_extended: bool = False) -> str:
        """Account one frame the simulator receives; returns the counter it lands in."""
        self.counts["frames"] += 1
        if is_extended or arbitration_id not in self._known or arbitration_id in self._own:
            kind = "unknown_id"
        else:
            msg = self._known[arbitration_id]
            if len(data) != msg.length:
                kind = "bad_dlc"
            elif arbitration_id == SYNC_ID:
                kind = "sync"
                self.cycle_commands.append(self.command)
            elif arbitration_id == TVC_CMD_ID:
                verdict = self._receiver.check(self._cmd_e2e.crc_ok(data), self._cmd_e2e.counter_of(data))
                kind = "cmd_accepted" if verdict == "accepted" else verdict
                if kind == "cmd_accepted":
                    sig = self._cmd.decode(bytes(data), decode_choices=False, scaling=True)
                    self.command = (sig["PitchCmd"], sig["YawCmd"])
            elif arbitration_id in self._demand:
                profile, receiver = self._demand[arbitration_id]
                verdict = receiver.check(profile.crc_ok(data), profile.counter_of(data))
                kind = "demand_accepted" if verdict == "accepted" else verdict
            elif arbitration_id == VEHICLE_CMD_ID and self._vehicle is not None:
                profile, receiver = self._vehicle
                verdict = receiver.check(profile.crc_ok(data), profile.counter_of(data))
                kind = "vehicle_cmd_accepted" if verdict == "accepted" else verdict
                if kind != "vehicle_cmd_accepted":
                    # also counted as a bad CRC or bad counter below
                    self.counts["vehicle_cmd_e2e_errors"] += 1
            elif arbitration_id == FAULT_CMD_ID:
                kind = "fault_cmds"  # a fault switch (no E2E); an index beyond the scenario is ignored
            else:
                raise UndefinedByContract(
                    f"the contract does not say how the simulator treats a received {msg.name} frame")
        self.counts[kind] += 1
        return kind
