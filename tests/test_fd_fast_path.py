"""The FD's per-step fast path (issue 10, session 8) against straightforward references, bit
for bit: ftmpc.mismatch_id.MismatchBank (both pairs' identifiers in one batched pass)
against PairMismatchIdentifier's single updates and the scalar loops, and the pair-mean
test of FaultDetector (ring of commands, shifted regressors, the batched bank) against the
session-7 formulation written out here (a numpy (4, n_taps + 1) command history rebuilt
every step, one identifier after the other). Harness and scripted runs cover the learning
phase, the trace cap, one pair held while the other learns, saturation holds, supervised
surfaces, window clears and alarms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ftmpc.fault_detection import _INNER_IDX, _OUTER_IDX, FaultDetector, FDState
from ftmpc.mismatch_id import MismatchBank, MismatchIdConfig, PairMismatchIdentifier
from tests.test_mismatch_id import Harness, mean_only


def _bits(x: object) -> bytes:
    return np.asarray(x, dtype=float).tobytes()  # signed zeros and NaN payloads included


def _regressor(rng: np.random.Generator, m: int, quiet: bool) -> list[float]:
    if quiet:  # forgetting winds P up to the cap
        return [0.0 if rng.random() < 0.5 else -0.0 for _ in range(m)]
    phi = (rng.normal(0.0, 0.3, m) * (rng.random(m) < 0.8)).tolist()
    return [-0.0 if f == 0.0 and rng.random() < 0.5 else f for f in phi]


def _quad(phi: list[float], Pphi: list[float]) -> float:
    acc = 0.0
    for f, x in zip(phi, Pphi, strict=True):
        acc += f * x
    return acc


@pytest.mark.parametrize(("seed", "n_taps"), [(0, 10), (1, 10), (2, 7)])
def test_bank_is_the_single_identifiers_bit_for_bit(seed: int, n_taps: int) -> None:
    """MismatchBank.predict / learn against two PairMismatchIdentifier updated one after the
    other: P φ, φᵀPφ, θᵀφ, θᵀd, θ and P after every step, over signed zeros, quiet phases
    that reach the trace cap, steps where only one pair (or none) learns, and an identifier
    of the bank updated on its own in between (the bank copies it back); P stays exactly
    symmetric and positive definite. (n_taps = 7 runs the generic loops, 10 the written-out
    ones.)"""
    cfg = MismatchIdConfig(n_taps=n_taps)
    rng = np.random.default_rng(seed)
    bank = MismatchBank(cfg)
    ref = [PairMismatchIdentifier(cfg), PairMismatchIdentifier(cfg)]
    capped = 0
    for k in range(1200):
        quiet = k < 150 or (k // 100) % 3 == 2
        phis = [_regressor(rng, n_taps, quiet), _regressor(rng, n_taps, quiet)]
        diffs = [_regressor(rng, n_taps, False), _regressor(rng, n_taps, quiet)]
        Pphi, Pl, quad, pred, pdif = bank.predict(phis, diffs)
        for q in (0, 1):
            want = ref[q].p_phi(phis[q])
            assert _bits(Pl[q]) == _bits(want) == _bits(Pphi[q])
            assert _bits(quad[q]) == _bits(_quad(phis[q], want))
            assert _bits(pred[q]) == _bits(ref[q].dot_theta(phis[q]))
            assert _bits(pdif[q]) == _bits(ref[q].dot_theta(diffs[q]))
        learn = (bool(rng.random() < 0.8), bool(rng.random() < 0.8))
        v = (float(rng.normal(0.0, 0.02)) + pred[0], float(rng.normal(0.0, 0.02)) + pred[1])
        var = ((0.02 / math.sqrt(2.0)) ** 2 + quad[0], (0.02 / math.sqrt(2.0)) ** 2 + quad[1])
        bank.learn(Pphi, learn, v, var)
        for q in (0, 1):
            if learn[q]:
                ref[q].learn_with(ref[q].p_phi(phis[q]), v[q], var[q])
        if k % 97 == 5:  # one identifier of the bank updated alone: a new array of its own
            phi = _regressor(rng, n_taps, False)
            for ident in (bank.pairs[1], ref[1]):
                ident.learn_with(ident.p_phi(phi), 0.01, 0.5)
        for q in (0, 1):
            assert _bits(bank.pairs[q].theta) == _bits(ref[q].theta)
            assert _bits(bank.pairs[q].P) == _bits(ref[q].P)
            assert bank.pairs[q].n_learned == ref[q].n_learned
        capped += float(np.trace(ref[0].P)) >= 0.999999 * float(n_taps) * cfg.prior_std**2
    assert capped > 50  # the cap was exercised
    for ident in bank.pairs:
        P = ident.P
        assert np.array_equal(P, P.T)
        assert np.linalg.eigvalsh(P).min() > 0.0


def test_bank_copy_is_independent() -> None:
    bank = MismatchBank()
    rng = np.random.default_rng(4)
    phis = [rng.normal(size=10).tolist(), rng.normal(size=10).tolist()]
    Pphi, *_ = bank.predict(phis, phis)
    bank.learn(Pphi, (True, True), (0.1, 0.2), (0.5, 0.5))
    c = bank.copy()
    P0 = [x.P for x in bank.pairs]
    Pphi, *_ = c.predict(phis, phis)
    c.learn(Pphi, (True, True), (0.1, 0.2), (0.5, 0.5))
    assert all(np.array_equal(x.P, p) for x, p in zip(bank.pairs, P0, strict=True))
    assert not np.array_equal(c.pairs[0].P, P0[0]) and c.pairs[0].n_learned == 2


class _ReferenceMeanTest:
    """The pair-mean statistic of FaultDetector._mean_test in its session-7 form: the
    commands in a numpy (4, n_taps + 1) history shifted every step, the regressors rebuilt
    from it, one PairMismatchIdentifier after the other (p_phi, dot_theta, learn_with), the
    whitening filter on a numpy (4, 3) state. Fed the same inputs as the detector's test,
    it must produce the same bits. Only the statistic and the identification (flags come
    from the detector: the reference reads them, so the freeze matches)."""

    def __init__(self, fd: FaultDetector) -> None:
        cfg = fd.config
        m = cfg.mismatch_id.n_taps
        self.cfg = cfg
        self.ids = [PairMismatchIdentifier(cfg.mismatch_id), PairMismatchIdentifier(cfg.mismatch_id)]
        self.hist = np.full((4, m + 1), math.nan)
        self.filt = np.zeros((4, 3))
        self.S = [[0.0, 0.0], [0.0, 0.0]]
        self.acc = [[0.0] * 12, [0.0] * 12]
        self.z = [math.nan, math.nan]
        self.n = 0

    def _whiten(self, i: int, obs: tuple[float, ...], x: float) -> float:
        eps = self.filt[i]
        e0, e1, e2 = float(eps[0]), float(eps[1]), float(eps[2])
        v0, v1, v2 = e0 + obs[9] * x, e1 + obs[10] * x, e2 + obs[11] * x
        eps[0] = obs[0] * v0 + obs[1] * v1 + obs[2] * v2
        eps[1] = obs[3] * v0 + obs[4] * v1 + obs[5] * v2
        eps[2] = obs[6] * v0 + obs[7] * v1 + obs[8] * v2
        return x + e0

    def step(
        self, e: list[float], u: list[float], held: list[bool], frozen: list[bool], cusum: list[list[float]]
    ) -> None:
        cfg = self.cfg
        obs_all = cfg.cusum_observer
        assert obs_all is not None
        m = cfg.mismatch_id.n_taps
        self.n += 1
        hist = self.hist
        hist[:, :-1] = hist[:, 1:]
        hist[:, -1] = u
        dphi = hist[:, :0:-1] - hist[:, -2::-1]
        if self.n <= m + 1:
            dphi[~np.isfinite(dphi)] = 0.0
        d = dphi.tolist()
        k = cfg.mean_drift
        ks = k / math.sqrt(2.0)
        for q, (a, b) in enumerate((_INNER_IDX, _OUTER_IDX)):
            sa = self._whiten(a, obs_all[q], e[a])
            sb = self._whiten(b, obs_all[q], e[b])
            S, acc = self.S[q], self.acc[q]
            if held[q]:
                S[0] = S[1] = 0.0
                acc[:] = [0.0] * 12
                self.z[q] = math.nan
                continue
            ident = self.ids[q]
            phi = [0.5 * (x + y) for x, y in zip(d[a], d[b], strict=True)]
            Pphi = ident.p_phi(phi)
            sw = cfg.cusum_sigma_deg[a] / math.sqrt(2.0)
            var = sw * sw + _quad(phi, Pphi)
            sd = math.sqrt(var)
            v = 0.5 * (sa + sb) - ident.dot_theta(phi)
            z = v / sd
            self.z[q] = z
            dz = (sa - sb - ident.dot_theta([x - y for x, y in zip(d[a], d[b], strict=True)])) / sd
            up, dn = S[0] + z - k, S[1] - z - k
            S[0] = up if up > 0.0 else 0.0
            S[1] = dn if dn > 0.0 else 0.0
            xa = (z + 0.5 * dz) / math.sqrt(2.0)
            xb = (z - 0.5 * dz) / math.sqrt(2.0)
            for j, xs, xp in ((0, xa, xb), (3, xb, xa), (6, -xa, -xb), (9, -xb, -xa)):
                t = acc[j] + xs - ks
                if t > 0.0:
                    acc[j] = t
                    acc[j + 1] += xp
                    acc[j + 2] += 1.0
                else:
                    acc[j] = acc[j + 1] = acc[j + 2] = 0.0
            h = cfg.mean_threshold[q]
            calm = abs(z) <= cfg.mean_freeze_sigma and S[0] <= 0.5 * h and S[1] <= 0.5 * h
            if calm and cfg.cusum_check:
                hc = 0.5 * cfg.cusum_threshold[a]
                calm = cusum[q][0] <= hc and cusum[q][1] <= hc
            if calm and not frozen[q]:
                ident.learn_with(Pphi, v, var)


def _compare(fd: FaultDetector, ref: _ReferenceMeanTest) -> None:
    st = fd.state
    assert st.mean_id is not None
    for q in (0, 1):
        assert _bits(st.mean[q]) == _bits(ref.S[q])
        assert _bits(st.mean_acc[q]) == _bits(ref.acc[q])
        assert _bits(st.mean_z[q]) == _bits(ref.z[q])
        assert _bits(st.mean_id[q].theta) == _bits(ref.ids[q].theta)
        assert _bits(st.mean_id[q].P) == _bits(ref.ids[q].P)
    assert _bits(st.mean_filter) == _bits(ref.filt)
    assert _bits(st.mean_u) == _bits(ref.hist)


@pytest.mark.parametrize(("seed", "n_taps"), [(11, 10), (12, 10), (13, 7)])
def test_pair_mean_fast_path_is_the_reference_bit_for_bit(seed: int, n_taps: int) -> None:
    """A detector with the pair-mean test on the plant-actuator harness (module docstring of
    tests/test_mismatch_id.py), 45 s: learning from the zero prior, saturation holds on
    one outer surface, the inner pair supervised for a while (the outer one learns
    alone), window clears, then both outer surfaces jammed until the alarm, then a lo
    jam: after every step the statistics, the attribution sums, z, θ, P, the whitening
    state and the command history equal the reference's bit for bit. With 10 taps (the
    default) the written-out dot products run, with 7 the generic loops."""
    fd = mean_only(mismatch_id=MismatchIdConfig(n_taps=n_taps))
    ref = _ReferenceMeanTest(fd)
    h = Harness(seed=seed)
    rng = np.random.default_rng(seed)
    u = np.zeros(4)
    flagged_steps = 0
    for k in range(1125):
        if k == 900:
            h.jam[2] = h.jam[3] = float(h.xp[2][0])
        if k == 1020:
            h.jam[3] = None
        u_next = h.command()
        r, y = h.step(u_next)
        sup = np.array([400 <= k < 460] * 2 + [False, False])
        sat = np.array([False, False, bool(300 <= k < 303), False])
        if 200 <= k < 230 and rng.random() < 0.2:
            sat[3] = True
        st_before = fd.state
        ready = st_before.filled.tolist()
        hold = list(st_before.mean_hold)
        out = fd.update(r, supervised=sup, measured_deg=y, command_deg=u, saturated=sat)
        fl = out.flagged.tolist()
        n = fd.config.n_eval
        rd = [min(x + 1, n) >= n for x in ready]
        m1 = fd.config.mismatch_id.n_taps + 1
        hold = [m1 if sat[i] else (x - 1 if x else 0) for i, x in enumerate(hold)]
        held = [
            bool(sup[a] or sup[b] or not (rd[a] and rd[b]) or hold[a] or hold[b])
            for a, b in (_INNER_IDX, _OUTER_IDX)
        ]
        # the freeze reads this step's flags of the other tests (the pair-mean test's own
        # come after its learning decision)
        frozen = [
            any(fl[i] and out.reasons[i] != "mean" for i in (a, b)) for a, b in (_INNER_IDX, _OUTER_IDX)
        ]
        ref.step(r.tolist(), u.tolist(), held, frozen, fd.state.cusum)
        _compare(fd, ref)
        flagged_steps += any(fl)
        clears = np.flatnonzero(out.flagged).tolist() + ([1] if k == 600 else [])
        for i in clears:  # (the supervisor would clear at a probe's start)
            fd.clear(int(i))
            q = 0 if i in _INNER_IDX else 1
            ref.S[q] = [0.0, 0.0]
            ref.acc[q] = [0.0] * 12
        u = u_next
    assert flagged_steps > 0
    assert fd.state.mean_id is not None and fd.state.mean_id[1].n_learned > 500


def _warm_up(fd: FaultDetector, h: Harness, n: int) -> np.ndarray:
    """``n`` steps of ``fd`` on the harness (each step's command applied the step after,
    as the controller does); returns the command to feed next."""
    u = np.zeros(4)
    for _ in range(n):
        un = h.command()
        r, y = h.step(un)
        fd.update(r, measured_deg=y, command_deg=u)
        u = un
    return u


def test_state_copy_carries_the_bank_and_is_independent() -> None:
    """FDState.copy of a detector mid-run: the copy continues bit for bit like the original
    (same inputs), and running it does not touch the original's identifiers or history."""
    fd = mean_only()
    h = Harness(seed=21)
    u = _warm_up(fd, h, 300)
    twin = FaultDetector(fd.config)
    twin.state = fd.state.copy()
    assert isinstance(twin.state, FDState)
    snap = fd.state.copy()
    inputs = []
    for _ in range(50):
        un = h.command()
        r, y = h.step(un)
        inputs.append((r, y, u))
        u = un
    for r, y, uu in inputs:
        twin.update(r, measured_deg=y, command_deg=uu)
    assert fd.state.mean_id is not None and snap.mean_id is not None
    for q in (0, 1):  # the original untouched by the twin's run
        assert _bits(fd.state.mean_id[q].P) == _bits(snap.mean_id[q].P)
        assert _bits(fd.state.mean_id[q].theta) == _bits(snap.mean_id[q].theta)
    assert _bits(fd.state.mean_u) == _bits(snap.mean_u)
    for r, y, uu in inputs:
        fd.update(r, measured_deg=y, command_deg=uu)
    assert twin.state.mean_id is not None
    for q in (0, 1):
        assert _bits(fd.state.mean_id[q].P) == _bits(twin.state.mean_id[q].P)
        assert _bits(fd.state.mean[q]) == _bits(twin.state.mean[q])
    assert _bits(fd.state.mean_u) == _bits(twin.state.mean_u)


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_detector_copies_and_pickles_continue_bit_for_bit(how: str) -> None:
    """A detector deep-copied or pickled mid-run (the bank's scratch arrays are views of one
    another, rebuilt on load) continues exactly like the original on the same inputs."""
    import copy
    import pickle

    fd = mean_only()
    h = Harness(seed=23)
    u = _warm_up(fd, h, 200)
    twin = copy.deepcopy(fd) if how == "deepcopy" else pickle.loads(pickle.dumps(fd))
    # the copy keeps the bank serving its own identifiers (else update() rebuilds it)
    bank = twin.state._mean_bank
    assert bank is not None and twin.state.mean_id is bank.pairs
    for _ in range(100):
        un = h.command()
        r, y = h.step(un)
        a = fd.update(r, measured_deg=y, command_deg=u)
        b = twin.update(r, measured_deg=y, command_deg=u)
        assert twin.state._mean_bank is bank
        assert a.flagged.tolist() == b.flagged.tolist()
        u = un
        assert fd.state.mean_id is not None and twin.state.mean_id is not None
        for q in (0, 1):
            assert _bits(fd.state.mean[q]) == _bits(twin.state.mean[q])
            assert _bits(fd.state.mean_id[q].P) == _bits(twin.state.mean_id[q].P)
            assert _bits(fd.state.mean_id[q].theta) == _bits(twin.state.mean_id[q].theta)
