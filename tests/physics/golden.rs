//! Golden digests: a 64-bit hash of the whole state and series after a short run of several
//! bundled scenes, one per engine path (tracers, ballistic-free inertial flight, the paper's
//! fixed-rate collisions with and without the TC guard, hard disks and Maxwell molecules under
//! NTC, the cellular flow). The values were recorded before the architecture rearrangement of
//! issue 16 and pin the engine's results bit for bit: a refactoring that changes no physics
//! must leave every digest as it is. A change that is meant to alter results (a new default,
//! a different random-number use) updates the table in the same commit and says why.
//!
//! The digest covers every stored bit, so it does not depend on the thread count or the SIMD
//! path chosen at run time (both are bit-identical by construction, tests/physics/engine.rs).

use sandstir::scene::{Scene, apply_override, bundled_text, parse_toml};
use sandstir::sim::Simulation;
use std::ops::ControlFlow;

/// FNV-1a over 64-bit words: order-sensitive, enough to tell any changed bit.
struct Fnv(u64);
impl Fnv {
    fn word(&mut self, w: u64) {
        for b in w.to_le_bytes() {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn floats(&mut self, v: &[f64]) {
        self.word(v.len() as u64);
        for x in v {
            self.word(x.to_bits());
        }
    }
}

fn digest(scene: &str, overrides: &[&str]) -> u64 {
    // A bundled name, or the text of a scene.
    let text = bundled_text(scene).unwrap_or(scene);
    let mut table = parse_toml(text).expect("toml");
    for kv in overrides {
        let (k, v) = kv.split_once('=').expect("key=value");
        apply_override(&mut table, k, v).expect("override");
    }
    let mut sim = Simulation::new(Scene::from_table(table).expect("scene")).expect("simulation");
    sim.run(&mut |_, _| ControlFlow::Continue(())).expect("run");
    let p = sim.particles();
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    for col in [&p.x, &p.y, &p.vx, &p.vy, &p.last_collision] {
        h.floats(col);
    }
    h.word(p.id.len() as u64);
    for &i in &p.id {
        h.word(i as u64);
    }
    let t = sim.totals();
    for w in [
        t.collisions,
        t.initiations,
        t.lonely,
        t.still,
        t.tc_elastic,
        t.dissipated.to_bits(),
        sim.step_index(),
    ] {
        h.word(w);
    }
    let s = sim.series();
    for col in [&s.t, &s.energy, &s.temperature, &s.dispersion, &s.dissipated] {
        h.floats(col);
    }
    for &c in &s.collisions {
        h.word(c);
    }
    h.0
}

/// Inertial grains with the paper's collisions in the oscillating Solomon-Gollub flow.
const CELLULAR: &str = "[particles]\ncount = 2000\n[flow]\nkind = \"cellular\"\nspeed = 1.0\ncells = 2\n\
    oscillation = 0.1\nomega = 3.0\n[drag]\ntau = 0.5\n[collisions]\nmodel = \"paper\"\ntau_c = 0.1\n\
    restitution = 0.8\n[run]\nt_end = 2.0\n";

/// Every scene below has a periodic flow. Since issue 17 their outputs sit at fixed phases of
/// the period by default, which changes dt (the period becomes a whole number of steps that the
/// record interval divides) and so every bit. `output.phase_align = false` keeps the plan these
/// digests were recorded with; that they still match shows the old path is unchanged.
const UNALIGNED: &str = "output.phase_align=false";

/// Since issue 22 the default scheme is "auto", which picks ETD4 with its longer step in
/// collisionless scenes (docs/model.md 1.2.2). Naming ETD2 keeps the plan the collisionless
/// digests below were recorded with; the collisional scenes pick ETD2 by themselves and keep
/// their digests unchanged, which shows that "auto" leaves them as they were.
const ETD2: &str = "drag.scheme=etd2";

/// (scene, overrides, digest). Short runs (a few thousand particle-steps to a few million).
const CASES: &[(&str, &[&str], u64)] = &[
    ("paper/fig1a", &["particles.count=2000", "run.t_end=6", ETD2, UNALIGNED], 0xb734ecea663c6fed),
    ("paper/fig1b", &["particles.count=2000", "run.t_end=1", UNALIGNED], 0x45e3c00f7a935431),
    ("paper/fig1c", &["particles.count=4000", "run.t_end=3", UNALIGNED], 0x58a9f8c73cd53269),
    (
        "paper/fig1c",
        &["particles.count=2000", "run.t_end=2", "collisions.tc=0.005", UNALIGNED],
        0xc320184accde0cd6,
    ),
    (
        "paper/fig3c",
        &["particles.count=3000", "run.t_end=1", "collisions.model=hard-disk", UNALIGNED],
        0x36169b70c6584609,
    ),
    (
        "paper/fig3c",
        &["particles.count=3000", "run.t_end=1", "collisions.model=maxwell", UNALIGNED],
        0x6d37fc8143273367,
    ),
    // Recorded at 33034f7, before the TC guard was written once (Restitution::tc_guarded).
    (
        "paper/fig3c",
        &[
            "particles.count=3000",
            "run.t_end=1",
            "collisions.model=hard-disk",
            "collisions.tc=0.01",
            UNALIGNED,
        ],
        0x18611248a01aa11d,
    ),
    (CELLULAR, &[UNALIGNED], 0x17c55e180ee53ccd),
    (
        "paper/fig1a",
        &["particles.count=2000", "run.t_end=6", "drag.tau=0", ETD2, UNALIGNED],
        0x1eba86a2854bc7ca,
    ),
    (
        "paper/fig3a",
        &["particles.count=1000", "run.t_end=2", "drag.tau=inf", ETD2, UNALIGNED],
        0x2f8c9e3ce17ca11f,
    ),
    // RK4's automatic dt follows the fourth-order limits since issue 22; the step it had
    // before, 0.5/198, given as run.dt, keeps the path these bits were recorded on.
    (
        "paper/fig3a",
        &[
            "particles.count=1000",
            "run.t_end=2",
            "drag.scheme=rk4",
            "run.dt=0.0025252525252525255",
            UNALIGNED,
        ],
        0xed9cc4ab9c620667,
    ),
    // Large enough that the engine splits every phase across threads.
    ("paper/fig1c", &["particles.count=200000", "run.t_end=0.1", UNALIGNED], 0xd40780c7928b907d),
    (
        "paper/fig3c",
        &["particles.count=200000", "run.t_end=0.05", "collisions.model=hard-disk", UNALIGNED],
        0x632d324efa1e4fcc,
    ),
];

/// The same kind of runs at the default, phase-aligned plan; recorded when issue 17 made it the
/// default (dt = T/P with P a multiple of the records per period, so these bits differ).
const ALIGNED: &[(&str, &[&str], u64)] = &[
    ("paper/fig1a", &["particles.count=2000", "run.t_end=6", ETD2], 0x71a0b2c8f110d662),
    ("paper/fig1c", &["particles.count=4000", "run.t_end=3"], 0x1b6cdc2910252fcc),
    // t_end = 2: records every 0.004 ask for 200 per period, P = 400 (396 unaligned).
    (
        "paper/fig3c",
        &["particles.count=3000", "run.t_end=2", "collisions.model=hard-disk"],
        0x86e9cba50653b6e0,
    ),
    (CELLULAR, &[], 0xda568ef61bf4f9ee),
    // The default "auto" scheme where the flow sets the step: ETD4 (recorded when issue 22
    // made it the default), for inertial grains, tracers and the cellular flow.
    ("paper/fig1a", &["particles.count=2000", "run.t_end=6"], 0xc161ec1911568f9f),
    ("paper/fig1a", &["particles.count=2000", "run.t_end=6", "drag.tau=0"], 0xe0b201a1b05b70b8),
    ("paper/fig3a", &["particles.count=1000", "run.t_end=2"], 0xb92a062a8e6a2ac5),
    (CELLULAR, &["collisions={model=\"none\"}"], 0x7f3eac41eb5cbd6e),
];

#[test]
fn bundled_runs_match_their_recorded_digests() {
    let mut wrong = Vec::new();
    for &(scene, overrides, want) in CASES.iter().chain(ALIGNED) {
        let got = digest(scene, overrides);
        eprintln!("({:?}, &{overrides:?}, {got:#018x}),", scene.lines().next().unwrap_or(""));
        if got != want {
            wrong.push(format!("{scene} {overrides:?}: {got:#018x}, recorded {want:#018x}"));
        }
    }
    assert!(wrong.is_empty(), "digests changed:\n{}", wrong.join("\n"));
}

#[test]
fn a_digest_tells_a_changed_seed() {
    // The control: one different random stream must change the digest.
    let (scene, overrides, recorded) = CASES[1];
    let mut changed = overrides.to_vec();
    changed.push("run.seed=2");
    assert_ne!(digest(scene, &changed), recorded);
}
