#!/usr/bin/env python3
"""Writes validation/quick/*/*.json and validation/full/*/*.json: the specs of every study of
`dlsm validate` (run `python3 validation/make_specs.py` after changing a case here; the JSON files
are what `dlsm validate` and `dlsm run` read)."""
import json, math, os, shutil

HERE = os.path.dirname(os.path.abspath(__file__))

def beam(d, law, stop, extra=None, vel=1.0, geom=None):
    sc = {"kind": "three_point_bending", "length_mm": 500, "depth_mm": 100, "span_mm": 400,
          "notch_depth_mm": 40, "thickness_mm": 100, "load_velocity_mm_s": vel}
    if geom:
        sc.update(geom)
    s = {"scenario": sc, "material": {"grade": "C20"}, "particle_size_mm": d, "law": law,
         "plane": "stress", "seed": 1, "loading": {"control": "constant"}, "stop": stop}
    if extra:
        s.update(extra)
    return s

def brittle(u):
    return {"kind": "brittle", "u_ultimate_mm": u}

def qb(theta=1.5, xi=0.5):
    return {"kind": "quasi_brittle", "theta": theta, "xi": xi, "gamma": 0.8}

def uniaxial(d, plane, nu, mode="tension"):
    return {"scenario": {"kind": "uniaxial", "width_mm": 100, "height_mm": 200, "mode": mode,
                         "load_velocity_mm_s": 5},
            "material": {"grade": "C20", "elastic": True, "nu": nu}, "particle_size_mm": d,
            "plane": plane, "loading": {"control": "constant"}}

def pwave(d, height):
    # A long elastic bar (plane stress, nu = 0.2), no damping, a sudden constant velocity on its
    # top face; the bottom face's reaction tells when the front arrives. Run to 1.4 x the
    # expected travel time.
    E, nu, rho, t = 29.9e9, 0.2, 2450.0, 0.1
    alpha = 2 * math.sqrt(3) / t
    kn = 2 * E / (alpha * (1 - nu))
    ks = 2 * (1 - 3 * nu) * E / (alpha * (1 - nu * nu))
    m = rho * math.sqrt(3) / 2 * (d * 1e-3) ** 2 * t
    dt = 0.5 * 2 / math.sqrt(6 * (kn + ks) / m)
    c = math.sqrt(E / (rho * (1 - nu * nu)))
    steps = int(1.4 * height * 1e-3 / c / dt) + 50
    return {"scenario": {"kind": "uniaxial", "width_mm": 100, "height_mm": height,
                         "mode": "compression", "load_velocity_mm_s": 100},
            "material": {"grade": "C20", "elastic": True, "nu": nu}, "particle_size_mm": d,
            "plane": "stress", "loading": {"control": "constant", "ramp_steps": 0},
            "solver": {"damping": 0.0}, "output": {"curve_every_steps": 2},
            "stop": {"max_steps": steps, "strain": 1.0}}

def lining_test(d, grade, vel=5.0):
    return {"scenario": {"kind": "lining_test", "load_velocity_mm_s": vel},
            "material": {"grade": grade}, "particle_size_mm": d,
            "law": qb(), "loading": {"control": "constant"}}

def rock(d, grade, lam, turn=0.0):
    s = {"scenario": {"kind": "lining_in_rock", "lambda": lam},
         "material": {"grade": grade}, "particle_size_mm": d, "law": qb()}
    if turn:
        s["lattice"] = {"orientation_deg": turn}
    return s

SMALL = {"length_mm": 200, "depth_mm": 40, "span_mm": 160, "notch_depth_mm": 16,
         "notch_width_mm": 1, "gauge_offset_mm": 4, "gauge_length_mm": 8}

def studies(quick):
    s = {}
    # 1. Elasticity
    d = 2.5 if quick else 1.25
    cases = {}
    stress = [0.0, 0.2, 1 / 3] if quick else [0.0, 0.1, 0.2, 0.3, 1 / 3]
    strain = [0.1, 0.25] if quick else [0.0, 0.1, 0.2, 0.25]
    for nu in stress:
        cases[f"uniaxial_stress_nu{nu:.3f}"] = uniaxial(d, "stress", nu)
    for nu in strain:
        cases[f"uniaxial_strain_nu{nu:.3f}"] = uniaxial(d, "strain", nu)
    cases["uniaxial_compression_stress_nu0.100"] = uniaxial(d, "stress", 0.1, "compression")
    pd = 5 if quick else 2.5
    cases["pwave_bar_1000mm"] = pwave(pd, 1000)
    cases["pwave_bar_2000mm"] = pwave(pd, 2000)
    s["1-elasticity"] = cases
    # 4. Brittle law (Fig. 7)
    d = 10 if quick else 5
    s["4-brittle"] = {f"brittle_u{u:.0f}e-4": beam(d, brittle(u * 1e-4), {"load_drop_fraction": 0.7})
                      for u in [4, 6, 8, 10]}
    # 5. Aggregates (Fig. 9): brittle mortar 6e-4 mm, aggregate 10e-4 mm
    # Both on a 200 x 40 mm beam (span 160, notch 16 mm) at D = 2 mm: the paper's 500 x 100 mm
    # beam at a lattice fine enough for 2-10 mm aggregates is hours of computing.
    if quick:
        d, geom, sizes = 2, SMALL, [4]
    else:
        d, geom, sizes = 2, SMALL, [4, 6, 8, 10]  # 2 mm would need D <= 1 mm (2 particles across)
    cases = {"homogeneous_mortar": beam(d, brittle(6e-4), {"load_drop_fraction": 0.7}, geom=geom),
             "homogeneous_aggregate": beam(d, brittle(10e-4), {"load_drop_fraction": 0.7}, geom=geom)}
    for a in sizes:
        cases[f"aggregates_{a:02d}mm"] = beam(
            d, brittle(6e-4), {"load_drop_fraction": 0.7}, geom=geom,
            extra={"heterogeneity": {"aggregates": {"diameter_mm": a, "area_fraction": 0.4,
                                                      "strength_ratio": 10 / 6}}})
    s["5-aggregates"] = cases
    # 6. Weibull (Fig. 11): the brittle law (as in the paper's Section 3.3) and the quasi-brittle
    # one. Each m is an ensemble of seeds: one realisation's peak scatters by 10-20% at m = 2
    # (a weak or strong bond at the notch tip), more than the trend between m = 2 and 8.
    d = 10 if quick else 5
    ms = [1.5, 3, 12] if quick else [1.5, 2, 3, 5, 8, 12]
    seeds = range(1, 13)
    cases = {"brittle_homogeneous": beam(d, brittle(6e-4), {"load_drop_fraction": 0.7})}
    for m in ms:
        for seed in seeds:
            b = beam(d, brittle(6e-4), {"load_drop_fraction": 0.7},
                     extra={"heterogeneity": {"weibull_m": m}})
            b["seed"] = seed
            cases[f"brittle_weibull_m{m:04.1f}_seed{seed:02d}"] = b
    cases["quasi_brittle_homogeneous"] = beam(d, qb(), {"load_drop_fraction": 0.7})
    for m in [2, 4, 8]:
        for seed in seeds:
            b = beam(d, qb(), {"load_drop_fraction": 0.7},
                     extra={"heterogeneity": {"weibull_m": m}})
            b["seed"] = seed
            cases[f"quasi_brittle_weibull_m{m:04.1f}_seed{seed:02d}"] = b
    s["6-weibull"] = cases
    # 7. Quasi-brittle grades (Figs. 12-13)
    d = 10 if quick else 5
    s["7-grades"] = {}
    for g in ["C20", "C40", "C60", "C80", "C100"]:
        b = beam(d, qb(), {"load_drop_fraction": 0.7})
        b["material"] = {"grade": g}
        s["7-grades"][f"quasi_brittle_{g}"] = b
    # 8. Particle-size objectivity
    ds = [20, 10] if quick else [20, 10, 5]
    stop = {"load_drop_fraction": 0.5} if quick else {"load_drop_fraction": 0.05, "cmod_mm": 1.5}
    s["8-particle-size"] = {f"quasi_brittle_D{dd:04.1f}mm": beam(dd, qb(), dict(stop))
                            for dd in ds}
    # 9. Linings (Figs. 15-17)
    cases = {"lining_test_C60": lining_test(50, "C60")}
    if quick:
        cases["rock_C60_lambda1.0"] = rock(100, "C60", 1.0)
    else:
        cases["lining_test_C100"] = lining_test(50, "C100")
        for g in ["C60", "C100"]:
            for lam in [0.5, 1.0, 2.0]:
                cases[f"rock_{g}_lambda{lam:.1f}"] = rock(100, g, lam)
        # The lattice turned against the specimen: what of the λ = 0.5 / 2 mirror difference
        # and of where the ring cracks first is the lattice's directions.
        for turn in [15.0, 30.0]:
            for lam in [0.5, 1.0, 2.0]:
                cases[f"rock_C60_lambda{lam:.1f}_turn{turn:.0f}"] = rock(100, "C60", lam, turn)
        # Convergence in the particle size (3 / 6 / 12 particles through the lining).
        for dd in [50, 25]:
            cases[f"rock_C60_lambda1.0_D{dd}"] = rock(dd, "C60", 1.0)
    s["9-linings"] = cases
    # 10. The regular and the irregular lattice side by side
    cases = {}
    for kind in ["regular", "irregular"]:
        lat = {"lattice": {"kind": "irregular"}} if kind == "irregular" else {}
        cases[f"block_{kind}"] = {
            "scenario": {"kind": "uniaxial", "notch_depth_mm": 10},
            "material": {"grade": "C20"}, "particle_size_mm": 5, "law": qb(), "seed": 1, **lat}
        cases[f"beam_{kind}"] = {
            "scenario": {"kind": "three_point_bending"}, "material": {"grade": "C20"},
            "particle_size_mm": 10, "law": qb(), "seed": 1, "stop": {"cmod_mm": 0.3}, **lat}
        # The lining test is refused on the irregular lattice (its thin wall bends too stiffly;
        # docs/model.md), the lining in rock not built on it yet.
    s["10-lattices"] = cases
    return s

for mode in ["quick", "full"]:
    root = os.path.join(HERE, mode)
    if os.path.isdir(root):
        shutil.rmtree(root)
    for study, cases in studies(mode == "quick").items():
        os.makedirs(os.path.join(root, study), exist_ok=True)
        for name, spec in cases.items():
            with open(os.path.join(root, study, name + ".json"), "w") as f:
                json.dump(spec, f, indent=2)
                f.write("\n")
