"""What the fuzz tests (tests/test_fuzz.py) send: a hypothesis strategy for one example's batch (an RNG seed,
a pool of float values, the mutations and signing modes that dominate), the recipes the RNG expands it
into (one per datagram: drawing each field through hypothesis costs ~0.1 ms, too slow for 10^5 frames),
and the code that turns a recipe into bytes — valid frames of every message the side accepts, signed with the key,
another key or not at all, replayed, then mutated (byte flips, bad flags, bad CRC, signature stripped or
made up, cut, wrong length, signed bit flipped, appended or spliced junk, all random).

A recipe's ``exact`` says whether the datagram's framing survived its mutation: then the receiver must
count exactly one outcome per frame; otherwise at least one for the whole datagram.
"""
from __future__ import annotations

import math
import random
import struct
from dataclasses import dataclass

from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as m2

from mavsign.signing import IFLAG_SIGNED, SIGNATURE_BLOCK_LEN, Signing, key_from_passphrase

KEY = key_from_passphrase("fuzz passphrase")
OTHER_KEY = key_from_passphrase("not the key")

# byte-level damage that keeps each frame's length and start byte (so one outcome per frame) ...
EXACT_MUTATIONS = ("none", "none", "none", "flip", "flags", "crc", "strip_sig", "add_sig")
# ... and damage that moves the framing
LOOSE_MUTATIONS = ("truncate", "length", "flag_flip", "extend", "splice", "random")
SIGN_MODES = ("key", "key", "none", "other", "replay")

INTERESTING = [0.0, -0.0, 0.5, 1.0, -1.0, 1.0000001, -1e-9, math.pi, -math.pi, 1.58, 3.2, 1e30, -3e38,
               float("nan"), float("inf"), float("-inf")]
FLOATS = st.one_of(st.floats(width=32), st.sampled_from(INTERESTING), st.floats(-1.25, 1.25, width=32))

VEHICLE_KINDS = ("sact", "sact", "sact", "command_long", "command_int", "heartbeat", "param_set",
                 "position_target", "attitude_target", "setup_signing", "request_data_stream", "v1", "random")
SERVICE_KINDS = ("step", "step", "step", "partial", "heartbeat", "sys_status", "command_ack", "statustext",
                 "attitude", "highres_imu", "v1", "random")


@dataclass
class Recipe:
    kind: str
    values: tuple
    nominal: bool          # service: in-range values from the RNG instead of ``values``
    time_mode: str
    target: tuple
    group: int
    command: int
    src: tuple
    sign: str
    mutation: str
    extra: int             # frames of another kind appended (a multi-frame datagram)

    @property
    def exact(self) -> bool:
        return self.mutation in EXACT_MUTATIONS and self.kind != "random"


@dataclass
class Batch:
    """What hypothesis chooses for one example: the RNG seed that expands it into datagrams, a pool of
    float values the frames carry, and which mutations and signing modes dominate."""
    seed: int
    pool: tuple
    mutations: tuple
    signs: tuple


BATCHES = st.builds(
    Batch, seed=st.integers(0, 2**32 - 1), pool=st.lists(FLOATS, min_size=1, max_size=12).map(tuple),
    mutations=st.sampled_from((EXACT_MUTATIONS + LOOSE_MUTATIONS, EXACT_MUTATIONS, LOOSE_MUTATIONS, ("none",),
                               ("none", "none", "none", "flip"))),
    signs=st.sampled_from((SIGN_MODES, ("key",), ("none",), ("none", "other", "replay"), ("replay", "key", "key"))))


def random_recipe(rng: random.Random, kinds: tuple, srcs: tuple, n_values: int, time_modes: tuple,
                  signs: tuple = SIGN_MODES, mutations: tuple = EXACT_MUTATIONS + LOOSE_MUTATIONS,
                  pool: tuple = ()) -> Recipe:
    """One datagram's recipe from the RNG; values from ``pool``, the interesting ones and uniform draws."""
    choices = list(pool) + INTERESTING
    return Recipe(kind=rng.choice(kinds),
                  values=tuple(rng.choice(choices) if rng.random() < 0.5 else rng.uniform(-1.25, 1.25)
                               for _ in range(n_values)),
                  nominal=rng.random() < 0.75, time_mode=rng.choice(time_modes),
                  target=rng.choice(((1, 1), (1, 1), (1, 1), (0, 0), (1, 0), (2, 1), (1, 2))),
                  group=rng.choice((0, 0, 0, 1, 255)), command=rng.choice((400, 400, 400, 176, 511, 0, 65535)),
                  src=rng.choice(srcs), sign=rng.choice(signs), mutation=rng.choice(mutations),
                  extra=rng.choice((0, 0, 0, 0, 1, 2)))


VEHICLE_SRCS = ((255, 190), (255, 190), (255, 190), (1, 1), (42, 7))
VEHICLE_TIME_MODES = ("current", "current", "current", "previous", "random")
SERVICE_SRCS = ((1, 1), (1, 1), (1, 1), (1, 1), (2, 1), (1, 2), (255, 190))
SERVICE_TIME_MODES = ("next", "next", "next", "next", "same", "back", "jump", "tiny", "random")


def vehicle_recipes(rng: random.Random, b: Batch, n: int) -> list[Recipe]:
    return [random_recipe(rng, VEHICLE_KINDS, VEHICLE_SRCS, 4, VEHICLE_TIME_MODES, b.signs, b.mutations, b.pool)
            for _ in range(n)]


def service_recipes(rng: random.Random, b: Batch, n: int) -> list[Recipe]:
    return [random_recipe(rng, SERVICE_KINDS, SERVICE_SRCS, 7, SERVICE_TIME_MODES, b.signs, b.mutations, b.pool)
            for _ in range(n)]


def _crc_fix(f: bytearray) -> None:
    """Recompute a MAVLink 2 frame's CRC (a message id of the dialect; others left alone)."""
    cls = m2.mavlink_map.get(f[7] | (f[8] << 8) | (f[9] << 16))
    if cls is None:
        return
    end = 10 + f[1]
    f[end:end + 2] = struct.pack("<H", m2.x25crc(bytes(f[1:end]) + bytes((cls.crc_extra,))).crc)


class Sender:
    """Turns recipes into datagrams for one receiver; keeps the frames it may replay."""

    def __init__(self) -> None:
        self.tx, self.other = Signing(KEY), Signing(OTHER_KEY)
        self.mavs: dict[tuple, m2.MAVLink] = {}
        self.history: list[bytes] = []        # key-signed frames sent whole (replay material)

    def mav(self, src: tuple) -> m2.MAVLink:
        if src not in self.mavs:
            self.mavs[src] = m2.MAVLink(None, srcSystem=src[0], srcComponent=src[1])
        return self.mavs[src]

    def pack(self, msg, src: tuple, v1: bool = False) -> bytes:
        mav = self.mav(src)
        buf = msg.pack(mav, force_mavlink1=v1)
        mav.seq = (mav.seq + 1) & 0xFF
        return buf

    def datagram(self, r: Recipe, frames: list[tuple[bytes, bool]], rng: random.Random
                 ) -> tuple[bytes, int, bool, str]:
        """(datagram, frames in it, whole: no byte of it damaged, signing: "key" | "other" | "replay" |
        "none") from unsigned frames (bytes, is_v1)."""
        if r.kind == "random":
            return rng.randbytes(rng.randrange(0, 300)), 1, False, "none"
        mode = "none" if frames[0][1] else r.sign
        if mode == "replay" and not self.history:
            mode = "key"
        if mode == "none":
            signed = [f for f, _ in frames]
        elif mode == "other":
            signed = [self.other.sign(f) for f, _ in frames]
        elif mode == "replay":
            signed = [rng.choice(self.history) for _ in frames]
        else:
            signed = [self.tx.sign(f) for f, _ in frames]
        whole = r.mutation == "none"
        if whole and mode == "key":
            self.history.extend(signed)
            del self.history[:-64]
        k = rng.randrange(len(signed))
        signed[k] = mutate_frame(signed[k], r.mutation, rng)
        return mutate_datagram(b"".join(signed), r.mutation, rng), len(signed), whole, mode


def mutate_frame(f: bytes, mutation: str, rng: random.Random) -> bytes:
    """The framing-preserving mutations (one frame; start byte and length kept)."""
    b = bytearray(f)
    v2 = b[0] == 0xFD
    if mutation == "flip":
        for _ in range(rng.randrange(1, 5)):
            i = rng.randrange(3, len(b)) if len(b) > 3 else 0
            b[i] ^= rng.randrange(1, 256)
    elif mutation == "flags" and v2:
        b[2] ^= rng.randrange(1, 128) << 1          # any flag but the signed bit
    elif mutation == "crc":
        end = 10 + b[1] if v2 else 6 + b[1]
        b[end] ^= rng.randrange(1, 256)
    elif mutation == "strip_sig" and v2 and b[2] & IFLAG_SIGNED:
        b = b[:-SIGNATURE_BLOCK_LEN]
        b[2] &= ~IFLAG_SIGNED & 0xFF
        _crc_fix(b)
    elif mutation == "add_sig" and v2:
        if b[2] & IFLAG_SIGNED:
            b[-6:] = rng.randbytes(6)                   # a made-up signature
        else:
            b[2] |= IFLAG_SIGNED
            _crc_fix(b)
            b += rng.randbytes(SIGNATURE_BLOCK_LEN)
    return bytes(b)


def mutate_datagram(data: bytes, mutation: str, rng: random.Random) -> bytes:
    """The mutations that move the framing (the whole datagram)."""
    if mutation == "truncate":
        return data[:rng.randrange(0, len(data))]
    if mutation == "length":
        b = bytearray(data)
        b[1] = rng.randrange(256)
        return bytes(b)
    if mutation == "flag_flip" and data[0] == 0xFD:
        b = bytearray(data)
        b[2] ^= IFLAG_SIGNED
        return bytes(b)
    if mutation == "extend":
        return data + rng.randbytes(rng.randrange(1, 40))
    if mutation == "splice":
        i = rng.randrange(len(data) + 1)
        return data[:i] + rng.randbytes(rng.randrange(1, 20)) + data[i:]
    if mutation == "random":
        return rng.randbytes(len(data))
    return data


# --- the vehicle's inputs (ground station -> vehicle) ----------------------------------------------------
def vehicle_frames(s: Sender, r: Recipe, now_us: int, prev_us: int, rng: random.Random) -> list[tuple[bytes, bool]]:
    out = [_vehicle_frame(s, r, r.kind, now_us, prev_us, rng)]
    for _ in range(r.extra):
        out.append(_vehicle_frame(s, r, rng.choice(VEHICLE_KINDS[:-2]), now_us, prev_us, rng))
    return out


def _vehicle_frame(s: Sender, r: Recipe, kind: str, now_us: int, prev_us: int, rng: random.Random):
    mav, (ts, tc), v = s.mav(r.src), r.target, r.values
    t = {"current": now_us, "previous": max(prev_us, 0)}.get(r.time_mode, rng.randrange(2**64))
    if kind == "sact":
        msg = mav.set_actuator_control_target_encode(t, r.group, ts, tc, [*v, 0.0, 0.0, 0.0, 0.0])
    elif kind == "command_long":
        p1 = rng.choice((0.0, 1.0, v[0]))
        msg = mav.command_long_encode(ts, tc, r.command, rng.randrange(256), p1, v[1], v[2], v[3], 0, 0, 0)
    elif kind == "command_int":
        msg = mav.command_int_encode(ts, tc, 0, r.command, 0, 0, rng.choice((0.0, 1.0, v[0])), v[1], v[2], v[3],
                                     rng.randrange(-2**31, 2**31), 0, v[0])
    elif kind == "heartbeat":
        msg = mav.heartbeat_encode(m2.MAV_TYPE_GCS, m2.MAV_AUTOPILOT_INVALID, 0, 0, m2.MAV_STATE_ACTIVE)
    elif kind == "param_set":
        msg = mav.param_set_encode(ts, tc, b"MPC_XY_P", v[0], 9)
    elif kind == "position_target":
        msg = mav.set_position_target_local_ned_encode(t & 0xFFFFFFFF, ts, tc, 1, 0, *v[:3], *v[1:], *v[:3],
                                                       v[3], v[0])
    elif kind == "attitude_target":
        msg = mav.set_attitude_target_encode(t & 0xFFFFFFFF, ts, tc, 0, list(v), v[0], v[1], v[2], v[3])
    elif kind == "setup_signing":
        msg = mav.setup_signing_encode(ts, tc, list(OTHER_KEY), rng.randrange(2**48))
    elif kind == "request_data_stream":
        msg = mav.request_data_stream_encode(ts, tc, 0, 50, 1)
    else:   # v1
        return s.pack(mav.heartbeat_encode(6, 8, 0, 0, 4), r.src, v1=True), True
    return s.pack(msg, r.src), False


# --- the service's inputs (vehicle -> ground station) ----------------------------------------------------
def _step_values(r: Recipe, rng: random.Random) -> tuple:
    if r.nominal:
        rpy = (rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-math.pi, math.pi))
        motors = tuple(rng.uniform(0.0, 1.0) for _ in range(4))
    else:
        rpy, motors = r.values[:3], r.values[3:7]
    return rpy, motors


def service_frames(s: Sender, r: Recipe, last_us: int, rng: random.Random) -> list[tuple[bytes, bool]]:
    mav, src = s.mav(r.src), r.src
    dt = {"next": 4000, "same": 0, "back": -4000, "jump": 2_000_000, "tiny": 50}.get(r.time_mode)
    t = max(last_us + dt, 0) if dt is not None else rng.randrange(2**64)
    ms = (t // 1000) & 0xFFFFFFFF
    rpy, motors = _step_values(r, rng)
    g = [rng.gauss(0.0, 0.3) for _ in range(3)]
    step = [
        mav.attitude_encode(ms, *rpy, *g),
        mav.local_position_ned_encode(ms, rng.gauss(0, 1), rng.gauss(0, 1), -1.0, 0.0, 0.0, rng.gauss(0, 0.1)),
        mav.actuator_output_status_encode(t, 4, list(motors) + [0.0] * 28),
        mav.highres_imu_encode(t, 0.0, 0.0, -9.8, *g, 0, 0, 0, 0, 0, 0, 0, 63, 0),
    ]
    kind = r.kind
    if kind == "step":
        msgs = ([mav.heartbeat_encode(2, 0, rng.choice((0, 128)), 0, 4)] if rng.random() < 0.2 else []) + step
    elif kind == "partial":
        msgs = rng.sample(step, rng.randrange(1, 5))
    elif kind == "heartbeat":
        msgs = [mav.heartbeat_encode(2, 0, rng.choice((0, 128, 255)), 0, 4)]
    elif kind == "sys_status":
        msgs = [mav.sys_status_encode(0, 0, 0, 0, 65535, -1, -1, 0, rng.randrange(65536), 0, 0, 0, 0)]
    elif kind == "command_ack":
        msgs = [mav.command_ack_encode(r.command, rng.randrange(256), 0, 0, *r.target)]
    elif kind == "statustext":
        msgs = [mav.statustext_encode(rng.randrange(8), rng.randbytes(rng.randrange(1, 50)))]
    elif kind == "attitude":
        msgs = [step[0]]
    elif kind == "highres_imu":
        msgs = [step[3]]
    else:   # v1 (or random: replaced whole by Sender.datagram)
        return [(s.pack(mav.heartbeat_encode(2, 0, 0, 0, 4), src, v1=True), True)]
    return [(s.pack(m, src), False) for m in msgs]
