"""FMCW signal chain: radar equation, beat-signal synthesis per virtual antenna, range / Doppler / angle
FFTs, CA-CFAR with the preset's false-alarm rate, detections.  numpy and scipy.

Beat signal of one scatterer (complex IQ sampling, chirp c of the frame at t_c = c T_chirp, sample k at
t_k = adc_start + k / fs from the ramp start, delay tau = L / c0, rate dtau = (dL/dt) / c0)::

    x[m, c, k] = A exp(j 2 pi [f_start (tau + dtau t_c) + (S tau + f_start dtau) t_k]) exp(-j k0 phi_m)

(the range-Doppler coupling kept, range migration within a frame and the S dtau t_k^2 term dropped; the
chirp-to-chirp phase uses dL/dt on the merge grid of 1/8 velocity bin, which lets echoes of one velocity
share their Doppler phasors).
Chirps are time-division MIMO: chirp c = loop n * tx + t is sent by TX t.  Virtual element m = t * rx + r
sits at p_tx(t) + p_rx(r) in the sensor's Y-Z plane (RadarSpec.tx_positions / rx_positions, in half
wavelengths; by default a line along +Y: y = (t rx + r) lambda / 2), with the array phase
phi_m = p_tx . u_tx + p_rx . u_rx for the unit directions u of the first and the last leg.
A = sqrt(Pt Gt Gr / L_sys) lambda sqrt_rcs / ((4 pi)^1.5 R_out R_back): the radar equation with the
Gaussian beam of the preset's 3 dB widths, G(az, el) = G0 exp(-4 ln 2 (az^2 / w_az^2 + el^2 / w_el^2)).

Thermal noise: complex white Gaussian, power k T0 F fs per sample (T0 = 290 K, noise bandwidth fs).

Scatterers closer than 1/8 of a range bin, 1/8 of a velocity bin and 1/(8 N) in direction sine (N the
virtual array's extent in half wavelengths along Y, and along Z where it has rows there) are
merged coherently before synthesis (their complex amplitudes, carrier phases included, summed: exact at
the chirp centre): a plate's thousand ray tubes cost one scatterer.

CFAR on the range-Doppler power map (summed over the M virtual antennas): training cells on both
sides in range (truncated at the edges) and in Doppler (cyclic) past the guard cells.  CA: threshold
= alpha * (mean of the training cells), alpha = F.isf(Pfa, 2M, 2 k_T): the cell under test over the
training mean is F(2M, 2 k_T)-distributed for noise, k_T the Satterthwaite shape of the training sum
(which counts the correlation of neighbouring cells that the Hann windows cause).  SO (smallest of the
range and the Doppler means): alpha solved numerically for the same Pfa.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .settings import C, RadarSpec

K_BOLTZMANN = 1.380649e-23
T0_K = 290.0
#: Merge grid: fractions of a bin (range, velocity) and of 1 / M in direction sine.
MERGE_FRACTION = 8
#: Path rates beyond this [m/s] (radial velocities beyond 10 km/s: a stage moving something absurdly fast)
#: are clipped to it; the Doppler they give aliases into +-v_max like any other.
MAX_PATH_RATE_MPS = 2.0e4

#: One detection (PLY vertex properties in this order).
DETECTION_DTYPE = np.dtype([
    ("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("range", "<f4"), ("azimuth", "<f4"), ("elevation", "<f4"),
    ("radial_velocity", "<f4"), ("rcs_dbsm", "<f4"), ("snr_db", "<f4"), ("instance_id", "<u4"),
    ("semantic_id", "<u4"), ("bounces", "u1"),
])


def gain_pattern(spec: RadarSpec, dirs: np.ndarray) -> np.ndarray:
    """Linear power gain [N] of one antenna toward unit directions [N, 3] of the sensor frame (REP 103)."""
    az = np.arctan2(dirs[:, 1], dirs[:, 0])
    el = np.arcsin(np.clip(dirs[:, 2], -1.0, 1.0))
    wa, we = math.radians(spec.azimuth_beamwidth_deg), math.radians(spec.elevation_beamwidth_deg)
    g = 10.0 ** (spec.gain_dbi / 10.0) * np.exp(-4.0 * math.log(2.0) * ((az / wa) ** 2 + (el / we) ** 2))
    return np.where(dirs[:, 0] > 0.0, g, 0.0)  # nothing radiated backwards


def noise_power_w(spec: RadarSpec) -> float:
    """Thermal noise power per complex ADC sample [W]."""
    return K_BOLTZMANN * T0_K * 10.0 ** (spec.noise_figure_db / 10.0) * spec.sample_rate_hz


@dataclass(frozen=True, eq=False)
class Echoes:
    """Point scatterers as the receiver sees them (sensor frame).

    Attributes:
        amplitude: [K] complex128 [sqrt(W)] at the chirp centre (carrier phase included).
        path_m: [K] round-trip path [m].  dldt_mps: [K] its rate [m/s].
        tx_dir, rx_dir: [K, 3] unit directions (sensor frame) of the first and the last leg.
        instance_id, semantic_id: [K] uint32.  bounces: [K] uint8.
    """

    amplitude: np.ndarray
    path_m: np.ndarray
    dldt_mps: np.ndarray
    tx_dir: np.ndarray
    rx_dir: np.ndarray
    instance_id: np.ndarray
    semantic_id: np.ndarray
    bounces: np.ndarray

    def take(self, idx) -> Echoes:
        return Echoes(*(getattr(self, f)[idx] for f in ("amplitude", "path_m", "dldt_mps", "tx_dir", "rx_dir",
                                                          "instance_id", "semantic_id", "bounces")))


def centre_frequency_hz(spec: RadarSpec) -> float:
    return C / spec.wavelength_m


def echoes_from_rcs(spec: RadarSpec, sqrt_rcs, path_m, back_m, dldt_mps, tx_dir, rx_dir, instance_id=None,
                    semantic_id=None, bounces=None) -> Echoes:
    """The radar equation: PO amplitudes [m] of scatterers at ``path_m`` (of which ``back_m`` the last leg)
    -> received amplitudes [sqrt W] with the carrier phase at the chirp centre."""
    sqrt_rcs = np.asarray(sqrt_rcs, np.complex128)
    n = len(sqrt_rcs)
    tx_dir = np.asarray(tx_dir, np.float64).reshape(n, 3)
    rx_dir = np.asarray(rx_dir, np.float64).reshape(n, 3)
    path_m = np.asarray(path_m, np.float64)
    back_m = np.asarray(back_m, np.float64)
    out_m = np.maximum(path_m - back_m, 1e-6)
    lam = spec.wavelength_m
    pt = 10.0 ** (spec.tx_power_dbm / 10.0) * 1e-3
    gains = gain_pattern(spec, tx_dir) * gain_pattern(spec, rx_dir)
    amp = np.sqrt(pt * gains / 10.0 ** (spec.system_loss_db / 10.0)) * lam / (4.0 * math.pi) ** 1.5
    amp = amp * sqrt_rcs / (out_m * np.maximum(back_m, 1e-6))
    phase = 2.0 * math.pi * centre_frequency_hz(spec) * path_m / C
    zeros = np.zeros(n, np.uint32)
    dldt = np.asarray(dldt_mps, np.float64).reshape(n)
    dldt = np.clip(np.where(np.isfinite(dldt), dldt, 0.0), -MAX_PATH_RATE_MPS, MAX_PATH_RATE_MPS)
    return Echoes(amp * np.exp(1j * phase), path_m, dldt, tx_dir, rx_dir,
                  zeros if instance_id is None else np.asarray(instance_id, np.uint32),
                  zeros if semantic_id is None else np.asarray(semantic_id, np.uint32),
                  np.ones(n, np.uint8) if bounces is None else np.asarray(bounces, np.uint8))


def merge_echoes(spec: RadarSpec, echoes: Echoes) -> Echoes:
    """Coherent merge of echoes that the radar cannot tell apart (see module docstring)."""
    if len(echoes.path_m) <= 1:
        return echoes
    q = MERGE_FRACTION
    iy, iz = spec.virtual_grid()
    du = 1.0 / (q * (max(iy) + 1))  # 1 / (8 N) for N elements along the axis: at most pi / 8 across the array
    cols = [np.round(echoes.path_m / (2.0 * spec.range_resolution_m / q)),
            np.round(echoes.dldt_mps / (2.0 * spec.velocity_resolution_mps / q)),
            np.round(echoes.tx_dir[:, 1] / du), np.round(echoes.rx_dir[:, 1] / du)]
    if spec.has_elevation:  # an array with rows in z also tells the Z direction sines apart
        dz = 1.0 / (q * (max(iz) + 1))
        cols += [np.round(echoes.tx_dir[:, 2] / dz), np.round(echoes.rx_dir[:, 2] / dz)]
    keys = np.stack(cols, axis=1).astype(np.int64)  # a line along +Y: only the Y direction sines matter
    uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    g = len(uniq)
    w = np.abs(echoes.amplitude)
    wsum = np.bincount(inverse, w, g) + 1e-300

    def mean(v):
        return np.bincount(inverse, w * v, g) / wsum

    path = mean(echoes.path_m)
    # each amplitude already holds its carrier phase at the chirp centre: the group's signal there is their
    # plain sum (the members' beat offsets from the group's delay vanish at the centre sample time)
    amp = echoes.amplitude
    amp_g = np.bincount(inverse, amp.real, g) + 1j * np.bincount(inverse, amp.imag, g)
    tx = np.stack([mean(echoes.tx_dir[:, i]) for i in range(3)], axis=1)
    rx = np.stack([mean(echoes.rx_dir[:, i]) for i in range(3)], axis=1)
    tx /= np.linalg.norm(tx, axis=1, keepdims=True) + 1e-300
    rx /= np.linalg.norm(rx, axis=1, keepdims=True) + 1e-300
    strongest = np.zeros(g, np.int64)
    order = np.lexsort((w, inverse))  # by group, then amplitude: the last of each group is its strongest
    strongest[inverse[order]] = order
    return Echoes(amp_g, path, mean(echoes.dldt_mps), tx, rx, echoes.instance_id[strongest],
                  echoes.semantic_id[strongest], echoes.bounces[strongest])


def virtual_positions(spec: RadarSpec) -> tuple[np.ndarray, np.ndarray]:
    """(p_tx [tx, 2], p_rx [rx, 2]) [m]: (y, z) of each antenna in the sensor's Y-Z plane."""
    half = 0.5 * spec.wavelength_m
    return (np.array(spec.tx_positions(), np.float64).reshape(-1, 2) * half,
            np.array(spec.rx_positions(), np.float64).reshape(-1, 2) * half)


def synthesize(spec: RadarSpec, echoes: Echoes, noise: bool, rng: np.random.Generator | None) -> np.ndarray:
    """The ADC cube [M, loops, samples] complex64 of one frame (M = tx * rx, virtual m = t * rx + r)."""
    ns, nl, ntx, nrx = spec.adc_samples, spec.loops_per_frame, spec.tx, spec.rx
    cube = np.zeros((ntx * nrx, nl, ns), np.complex64)
    if len(echoes.path_m):
        tau = echoes.path_m / C
        dtau = echoes.dldt_mps / C
        f0 = spec.start_frequency_ghz * 1e9
        fc = centre_frequency_hz(spec)
        tk = spec.adc_start_time_us * 1e-6 + np.arange(ns) / spec.sample_rate_hz
        t_mid = spec.adc_start_time_us * 1e-6 + 0.5 * ns / spec.sample_rate_hz
        beat = spec.slope_hz_per_s * tau + f0 * dtau
        # samples: the beat, its phase referenced to the chirp centre (the amplitude carries fc tau there)
        rng_vec = np.exp(2j * math.pi * np.outer(beat, tk - t_mid)).astype(np.complex64)  # [I, ns]
        ytx, yrx = virtual_positions(spec)
        k0 = 2.0 * math.pi / spec.wavelength_m
        # echoes grouped by their path rate on the merge grid (1/8 velocity bin): one Doppler phasor per group,
        # so the cost is (echoes x rx x samples) + (groups x loops x rx x samples) per TX, not echoes x loops x ...
        step = 2.0 * spec.velocity_resolution_mps / MERGE_FRACTION
        vkey, group = np.unique(np.round(echoes.dldt_mps / step).astype(np.int64), return_inverse=True)
        group = group.reshape(-1)
        n_g = len(vkey)
        from scipy.sparse import csr_matrix

        onehot = csr_matrix((np.ones(len(group), np.complex64), (group, np.arange(len(group)))),
                            shape=(n_g, len(group)))
        dtau_g = vkey * step / C
        for t in range(ntx):
            t_c = (np.arange(nl) * ntx + t) * spec.chirp_period_s
            dop = np.exp(2j * math.pi * fc * np.outer(t_c, dtau_g)).astype(np.complex64)  # [nl, G]
            steer = np.exp(-1j * k0 * ((echoes.tx_dir[:, 1:3] @ ytx[t])[:, None] + echoes.rx_dir[:, 1:3] @ yrx.T))
            w = (echoes.amplitude[:, None] * steer).astype(np.complex64)  # [I, rx]
            per_group = np.stack([onehot @ (w[:, r, None] * rng_vec) for r in range(nrx)], axis=1)  # [G, rx, ns]
            cube[t * nrx:(t + 1) * nrx] = (dop @ per_group.reshape(n_g, nrx * ns)).reshape(nl, nrx, ns) \
                .transpose(1, 0, 2)
    if noise:
        sigma = math.sqrt(noise_power_w(spec) / 2.0)
        cube += (rng.normal(0.0, sigma, cube.shape) + 1j * rng.normal(0.0, sigma, cube.shape)).astype(np.complex64)
    return cube


def windows(spec: RadarSpec) -> tuple[np.ndarray, np.ndarray]:
    """Periodic Hann windows (range [samples], Doppler [loops])."""
    from scipy.signal import get_window

    return get_window("hann", spec.adc_samples), get_window("hann", spec.loops_per_frame)


def range_doppler(spec: RadarSpec, cube: np.ndarray) -> np.ndarray:
    """[M, loops, samples] complex: range FFT (last axis), Doppler FFT (fftshift: bin loops/2 = 0 m/s)."""
    wr, wd = windows(spec)
    rf = np.fft.fft(cube * wr[None, None, :], axis=2)
    return np.fft.fftshift(np.fft.fft(rf * wd[None, :, None], axis=1), axes=1)


def cell_noise_power(spec: RadarSpec) -> float:
    """Expected noise power of one range-Doppler cell summed over the virtual antennas [W]."""
    wr, wd = windows(spec)
    return noise_power_w(spec) * float(np.sum(wr ** 2) * np.sum(wd ** 2)) * spec.virtual_antennas


def _window_correlation(w: np.ndarray, lag_max: int) -> np.ndarray:
    """Power correlation |c_l|^2 of FFT bins l apart under window w (white noise), l = 0 .. lag_max."""
    n = len(w)
    w2 = w ** 2
    k = np.arange(n)
    c = np.array([abs(np.sum(w2 * np.exp(-2j * math.pi * lag * k / n))) / np.sum(w2) for lag in range(lag_max + 1)])
    return c ** 2


def _block_sum(rho: np.ndarray, count: int) -> float:
    """sum_{i, j < count} rho(|i - j|)."""
    return float(sum(rho[min(abs(i - j), len(rho) - 1)] if abs(i - j) < len(rho) else 0.0
                     for i in range(count) for j in range(count)))


def _mean_shape(n: int, rho: np.ndarray, m: int) -> float:
    """Satterthwaite gamma shape of the mean of n contiguous training cells (each a sum over m antennas)."""
    srho = _block_sum(rho, n)
    return n * n * m / srho if srho > 0 else 0.0


def _gamma_shape_pair(n_left: int, n_right: int, rho: np.ndarray, m: int) -> float:
    """Shape of the mean of two separate windows of n_left and n_right cells (uncorrelated with each other)."""
    n = n_left + n_right
    srho = _block_sum(rho, n_left) + _block_sum(rho, n_right)
    return n * n * m / srho if srho > 0 else 0.0


def so_alpha(pfa: float, m: int, k_a: float, k_b: float) -> float:
    """Threshold factor of the smallest-of CFAR: P(CUT > alpha min(mean_a, mean_b)) = pfa for noise, with
    CUT / mu ~ Gamma(m) and mean_i / mu ~ Gamma(k_i, scale m / k_i) independent."""
    from scipy import integrate, optimize, special, stats

    ga, gb = stats.gamma(k_a, scale=m / k_a), stats.gamma(k_b, scale=m / k_b)
    top = max(ga.ppf(1 - 1e-13), gb.ppf(1 - 1e-13))

    sa, sb = m / k_a, m / k_b
    la, lb = -special.gammaln(k_a) - k_a * math.log(sa), -special.gammaln(k_b) - k_b * math.log(sb)

    def pdf(z, k, s, log_norm):  # the gamma densities written with scipy.special (10x faster than stats')
        return math.exp(log_norm + (k - 1.0) * math.log(z) - z / s) if z > 0.0 else 0.0

    def rate(alpha: float) -> float:
        def f(z):
            a_sf, b_sf = special.gammaincc(k_a, z / sa), special.gammaincc(k_b, z / sb)
            return special.gammaincc(m, alpha * z) * (pdf(z, k_a, sa, la) * b_sf + pdf(z, k_b, sb, lb) * a_sf)

        return integrate.quad(f, 0.0, top, limit=400, points=[m])[0]

    root = optimize.brentq(lambda la: math.log(max(rate(math.exp(la)), 1e-300)) - math.log(pfa), -5.0, 12.0,
                           xtol=1e-12)
    return math.exp(root)


def cfar_threshold_factors(spec: RadarSpec, ns: int, nl: int) -> dict:
    """{(n_left, n_right): alpha} per range-window truncation, and the (range, Doppler) shapes.

    ``ca``: alpha = F.isf(Pfa, 2M, 2 k) for the mean of all training cells (k its Satterthwaite shape);
    ``so``: alpha of the smallest of the range mean and the Doppler mean (:func:`so_alpha`).
    """
    from scipy.stats import f as fdist

    g, t, m = spec.cfar_guard_cells, spec.cfar_training_cells, spec.virtual_antennas
    wr, wd = windows(spec)
    rho_r, rho_d = _window_correlation(wr, t), _window_correlation(wd, t)
    n_d = 2 * t if nl > 2 * (g + t) else 0
    s_d = 2.0 * _block_sum(rho_d, t) if n_d else 0.0
    out = {}
    idx = np.arange(ns)
    for key in set(zip(np.clip(idx - g, 0, t).tolist(), np.clip(ns - 1 - idx - g, 0, t).tolist())):
        n_r = key[0] + key[1]
        if spec.cfar_mode == "so" and n_d and n_r:
            k_r = _gamma_shape_pair(key[0], key[1], rho_r, m)
            k_d = n_d * n_d * m / s_d
            out[key] = so_alpha(spec.false_alarm_rate, m, k_r, k_d)
        else:
            n_tot = n_d + n_r
            srho = s_d + _block_sum(rho_r, key[0]) + _block_sum(rho_r, key[1])
            k_t = n_tot * n_tot * m / srho if srho > 0 else 0.0
            out[key] = float(fdist.isf(spec.false_alarm_rate, 2 * m, 2 * k_t)) if k_t > 0 else np.inf
    return out


_ALPHA_CACHE: dict = {}


def cfar(spec: RadarSpec, power: np.ndarray, noise_floor: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """CA-CFAR (``cfar_mode = "ca"``) or smallest-of CFAR (``"so"``) on a range-Doppler power map
    [loops, samples] (summed over M antennas).

    Training: cfar_training_cells on each side past cfar_guard_cells, in range (truncated at the map's
    edges) and in Doppler (cyclic).  ``ca`` averages all of them; ``so`` takes the smaller of the range
    mean and the Doppler mean, so that a strong target (or the zero-Doppler clutter) in one direction
    does not mask its neighbours.  alpha gives the preset's false-alarm rate on noise (see
    :func:`cfar_threshold_factors`).

    Args:
        noise_floor: added to the training means (the expected noise level when the cube has no noise).
    Returns:
        (detected [loops, samples] bool, threshold [loops, samples]).
    """
    from scipy.ndimage import correlate1d

    g, t = spec.cfar_guard_cells, spec.cfar_training_cells
    nl, ns = power.shape
    kern = np.zeros(2 * (g + t) + 1)
    kern[:t] = 1.0
    kern[-t:] = 1.0
    n_d = 2 * t if nl > 2 * (g + t) else 0
    dop_sum = correlate1d(power, kern, axis=0, mode="wrap") if n_d else np.zeros_like(power)
    rng_sum = correlate1d(power, kern, axis=1, mode="constant", cval=0.0)
    idx = np.arange(ns)
    n_left, n_right = np.clip(idx - g, 0, t), np.clip(ns - 1 - idx - g, 0, t)
    key = (spec.cfar_mode, spec.cfar_guard_cells, spec.cfar_training_cells, spec.false_alarm_rate,
           spec.virtual_antennas, spec.adc_samples, spec.loops_per_frame, ns, nl)  # all the factors depend on
    if key not in _ALPHA_CACHE:
        _ALPHA_CACHE[key] = cfar_threshold_factors(spec, ns, nl)
    table = _ALPHA_CACHE[key]
    alpha = np.array([table[(int(a), int(b))] for a, b in zip(n_left, n_right)])
    n_r = (n_left + n_right).astype(np.float64)
    if spec.cfar_mode == "so" and n_d:
        mean_r = np.where(n_r > 0, rng_sum / np.maximum(n_r, 1)[None, :], np.inf)
        mean = np.minimum(mean_r, dop_sum / n_d) + noise_floor
    else:
        mean = (dop_sum + rng_sum) / np.maximum(n_r + n_d, 1)[None, :] + noise_floor
    threshold = alpha[None, :] * mean
    return power > threshold, threshold


def _local_max(power: np.ndarray) -> np.ndarray:
    """Cells not below any of their 8 neighbours (Doppler cyclic, range clamped)."""
    from scipy.ndimage import maximum_filter

    return power >= maximum_filter(power, size=3, mode=("wrap", "nearest"))


def _parabolic(lo: np.ndarray, mid: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Sub-bin offset of a peak from three log-power samples (clamped to +-0.5)."""
    den = lo - 2.0 * mid + hi
    off = np.where(np.abs(den) > 1e-12, 0.5 * (lo - hi) / np.where(den == 0, 1.0, den), 0.0)
    return np.clip(off, -0.5, 0.5)


def detect(spec: RadarSpec, rd: np.ndarray, noise: bool, echoes: Echoes | None = None) -> tuple[np.ndarray,
                                                                                                 np.ndarray]:
    """Detections of one frame from its range-Doppler cube [M, loops, samples].

    Returns:
        (detections [D] DETECTION_DTYPE, power map [loops, samples] in units of the cell noise power).
    """
    nl, ns = rd.shape[1], rd.shape[2]
    power = np.sum(np.abs(rd) ** 2, axis=0)
    floor = cell_noise_power(spec)
    hit, _ = cfar(spec, power, 0.0 if noise else floor)
    r_bin = np.arange(ns) * spec.range_resolution_m
    in_range = (r_bin >= spec.min_range_m) & (r_bin <= spec.max_range_m)
    hit &= in_range[None, :] & _local_max(power) & (power > 0.0)
    dn, dk = np.nonzero(hit)
    if len(dn):  # the field of view: detections outside its azimuths are not reported
        inside = np.abs(_angles(spec, rd[:, dn, dk], (dn - nl // 2) * spec.velocity_resolution_mps)[0]) \
            <= math.radians(0.5 * spec.azimuth_fov_deg) + 1e-9
        dn, dk = dn[inside], dk[inside]
    out = np.zeros(len(dn), DETECTION_DTYPE)
    if len(dn):
        lp = 10.0 * np.log10(power + floor * 1e-12)
        k_lo, k_hi = np.clip(dk - 1, 0, ns - 1), np.clip(dk + 1, 0, ns - 1)
        k_off = _parabolic(lp[dn, k_lo], lp[dn, dk], lp[dn, k_hi])
        d_off = _parabolic(lp[(dn - 1) % nl, dk], lp[dn, dk], lp[(dn + 1) % nl, dk])
        # the peak of each parabola: undoes most of the windows' scalloping loss (up to 1.4 dB each for Hann)
        peak_db = lp[dn, dk] - 0.25 * (lp[dn, k_lo] - lp[dn, k_hi]) * k_off \
            - 0.25 * (lp[(dn - 1) % nl, dk] - lp[(dn + 1) % nl, dk]) * d_off
        rng_m = (dk + k_off) * spec.range_resolution_m
        vel = (dn + d_off - nl // 2) * spec.velocity_resolution_mps
        az, el = _angles(spec, rd[:, dn, dk], vel)
        wr, wd = windows(spec)
        peak = 10.0 ** (peak_db / 10.0)
        p_rx = peak / (spec.virtual_antennas * np.sum(wr) ** 2 * np.sum(wd) ** 2)
        dirs = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=1)
        g = gain_pattern(spec, dirs)
        pt = 10.0 ** (spec.tx_power_dbm / 10.0) * 1e-3
        lam = spec.wavelength_m
        sigma = p_rx * (4.0 * math.pi) ** 3 * np.maximum(rng_m, 1e-3) ** 4 * 10.0 ** (spec.system_loss_db / 10.0) \
            / (pt * np.maximum(g, 1e-30) ** 2 * lam ** 2)
        out["x"], out["y"], out["z"] = rng_m * dirs[:, 0], rng_m * dirs[:, 1], rng_m * dirs[:, 2]
        out["range"], out["azimuth"], out["elevation"] = rng_m, az, el
        out["radial_velocity"] = vel
        out["rcs_dbsm"] = 10.0 * np.log10(np.maximum(sigma, 1e-30))
        out["snr_db"] = 10.0 * np.log10(np.maximum(peak, 1e-300) / floor)
        if echoes is not None and len(echoes.path_m):
            _label(spec, out, dn, dk, echoes, nl)
    return out, power / floor


def _angles(spec: RadarSpec, snapshots: np.ndarray, vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(azimuth [D], elevation [D]) [rad] of each detection from its virtual-array snapshot [M, D].

    The snapshot (TDM Doppler compensated) is placed on the virtual array's grid of half wavelengths
    (RadarSpec.virtual_grid; elements at one place summed) and 2-D FFT beamformed, zero padded; the peak
    (parabolic sub-bin) gives the direction sines u_y = cos(el) sin(az), u_z = sin(el).  An array with one
    row in z measures azimuth only: elevation 0, az = asin(u_y).
    """
    m = spec.virtual_antennas
    d = snapshots.shape[1]
    if m == 1:
        return np.zeros(d), np.zeros(d)
    fd = 2.0 * vel / spec.wavelength_m
    t_slot = (np.arange(m) // spec.rx) * spec.chirp_period_s
    comp = snapshots * np.exp(-2j * math.pi * np.outer(t_slot, fd))
    iy, iz = spec.virtual_grid()
    ny, nz = max(iy) + 1, max(iz) + 1
    grid = np.zeros((ny, nz, d), np.complex128)
    np.add.at(grid, (np.array(iy), np.array(iz)), comp)
    n_y = max(256, 8 * ny)
    n_z = 1 if nz == 1 else max(128, 16 * nz)
    spec_a = np.abs(np.fft.fftshift(np.fft.fft2(grid, s=(n_y, n_z), axes=(0, 1)), axes=(0, 1)))
    flat = spec_a.reshape(n_y * n_z, d)
    best = np.argmax(flat, axis=0)
    by, bz = best // n_z, best % n_z
    cols = np.arange(d)
    lp = np.log(spec_a + 1e-300)
    off_y = _parabolic(lp[(by - 1) % n_y, bz, cols], lp[by, bz, cols], lp[(by + 1) % n_y, bz, cols])
    u_y = -2.0 * (by + off_y - n_y // 2) / n_y  # phase -pi u per element at lambda / 2
    if n_z == 1:
        return np.arcsin(np.clip(u_y, -1.0, 1.0)), np.zeros(d)
    off_z = _parabolic(lp[by, (bz - 1) % n_z, cols], lp[by, bz, cols], lp[by, (bz + 1) % n_z, cols])
    u_z = np.clip(-2.0 * (bz + off_z - n_z // 2) / n_z, -1.0, 1.0)
    el = np.arcsin(u_z)
    az = np.arcsin(np.clip(u_y / np.maximum(np.cos(el), 1e-12), -1.0, 1.0))
    return az, el


def _label(spec: RadarSpec, out: np.ndarray, dn, dk, echoes: Echoes, nl: int) -> None:
    """instance_id / semantic_id / bounces of each detection: the strongest echo within one bin of it."""
    rb = echoes.path_m / 2.0 / spec.range_resolution_m
    db = (echoes.dldt_mps / 2.0 / spec.velocity_resolution_mps + nl // 2) % nl
    w = np.abs(echoes.amplitude)
    for j in range(len(dn)):
        dd = np.abs(db - dn[j])
        near = (np.abs(rb - dk[j]) <= 1.5) & (np.minimum(dd, nl - dd) <= 1.5)
        if np.any(near):
            i = np.flatnonzero(near)[np.argmax(w[near])]
            out["instance_id"][j] = echoes.instance_id[i]
            out["semantic_id"][j] = echoes.semantic_id[i]
            out["bounces"][j] = echoes.bounces[i]
