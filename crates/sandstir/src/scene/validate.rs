//! Range checks for every scene field. Each error names the dotted key, the value and the
//! valid range, so that the CLI and Python can show it unchanged.

use super::{CollisionSpec, FlowSpec, Init, Scene};
use crate::error::{Error, Result};

fn positive(field: &str, v: f64) -> Result<()> {
    if v > 0.0 && v.is_finite() { Ok(()) } else { Err(Error::param(field, v, "must be a finite number > 0")) }
}
fn non_negative(field: &str, v: f64) -> Result<()> {
    if v >= 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(Error::param(field, v, "must be a finite number >= 0"))
    }
}
fn finite(field: &str, v: f64) -> Result<()> {
    if v.is_finite() { Ok(()) } else { Err(Error::param(field, v, "must be finite")) }
}
fn unit(field: &str, v: f64) -> Result<()> {
    if (0.0..=1.0).contains(&v) { Ok(()) } else { Err(Error::param(field, v, "must lie in [0, 1]")) }
}

/// Largest particle count: slots and ids are 32-bit.
pub const MAX_PARTICLES: usize = (u32::MAX - 1) as usize;

impl Scene {
    /// Checks every field's range and the consistency between sections.
    pub fn validate(&self) -> Result<()> {
        positive("box.length", self.domain.length)?;
        let n = self.particles.count;
        if n == 0 || n > MAX_PARTICLES {
            return Err(Error::param("particles.count", n, format!("must lie in [1, {MAX_PARTICLES}]")));
        }
        if self.particles.init == Init::Maxwell {
            non_negative("particles.temperature", self.particles.temperature)?;
        }
        match &self.flow {
            FlowSpec::Sine { alpha, period, .. } => {
                finite("flow.alpha", *alpha)?;
                positive("flow.period", *period)?;
            }
            FlowSpec::Cellular { speed, cells, oscillation, omega } => {
                finite("flow.speed", *speed)?;
                if *cells == 0 || cells % 2 == 1 || *cells > 1 << 20 {
                    return Err(Error::param(
                        "flow.cells",
                        cells,
                        "must be even and >= 2: for odd n, sin(n pi (x + L)/L) = -sin(n pi x/L), so \
                         the cellular flow is anti-periodic and does not fit a periodic box",
                    ));
                }
                finite("flow.oscillation", *oscillation)?;
                non_negative("flow.omega", *omega)?;
            }
            FlowSpec::Still {} => {}
            FlowSpec::Uniform { velocity } => {
                finite("flow.velocity[0]", velocity[0])?;
                finite("flow.velocity[1]", velocity[1])?;
            }
        }
        let tau = self.drag.tau;
        if tau.is_nan() || tau < 0.0 {
            return Err(Error::param("drag.tau", tau, "must be >= 0 (0 = tracers, inf = no drag)"));
        }
        self.validate_forces()?;
        self.validate_collisions()?;
        positive("run.t_end", self.run.t_end)?;
        if let Some(dt) = self.run.dt.value() {
            positive("run.dt", dt)?;
            if dt > self.run.t_end {
                return Err(Error::param(
                    "run.dt",
                    dt,
                    format!("must not exceed run.t_end = {}", self.run.t_end),
                ));
            }
        }
        if let Some(e) = self.output.every.value() {
            positive("output.every", e)?;
        }
        if let Some(e) = self.output.snapshot_every.value() {
            positive("output.snapshot_every", e)?;
        }
        let pb = self.analysis.per_box;
        if !(pb > 0.0 && pb <= n as f64) {
            return Err(Error::param(
                "analysis.per_box",
                pb,
                format!("must lie in (0, particles.count = {n}]"),
            ));
        }
        let a = &self.analysis;
        positive("analysis.pair_spacings", a.pair_spacings)?;
        if !(1..=crate::analysis::clustering::pairs::MAX_BINS).contains(&a.pair_bins) {
            return Err(Error::param(
                "analysis.pair_bins",
                a.pair_bins,
                format!("must lie in 1..={}", crate::analysis::clustering::pairs::MAX_BINS),
            ));
        }
        if !(1..=64).contains(&a.scales_per_octave) {
            return Err(Error::param(
                "analysis.scales_per_octave",
                a.scales_per_octave,
                "must lie in 1..=64",
            ));
        }
        for (i, m) in a.record.iter().enumerate() {
            if a.record[..i].contains(m) {
                return Err(Error::param("analysis.record", m.column(), "is listed twice"));
            }
        }
        for (i, m) in a.snapshots.iter().enumerate() {
            if a.snapshots[..i].contains(m) {
                return Err(Error::param("analysis.snapshots", m.name(), "is listed twice"));
            }
        }
        Ok(())
    }

    /// beta or the density ratio, gravity, and what they need of tau and the initial state.
    fn validate_forces(&self) -> Result<()> {
        let d = &self.drag;
        match (d.beta, d.density_ratio) {
            (Some(_), Some(_)) => {
                return Err(Error::Inconsistent(
                    "drag: give beta or density_ratio, not both (beta = 3 / (1 + 2 density_ratio))".into(),
                ));
            }
            (Some(b), None) if !(0.0..=3.0).contains(&b) => {
                return Err(Error::param(
                    "drag.beta",
                    b,
                    "must lie in [0, 3] (0 heavy grains, 1 neutrally buoyant, 3 bubbles)",
                ));
            }
            (None, Some(r)) if r.is_nan() || r < 0.0 => {
                return Err(Error::param(
                    "drag.density_ratio",
                    r,
                    "must be >= 0 (rho_p / rho_f; inf allowed)",
                ));
            }
            _ => {}
        }
        if let Some(g) = self.forces.gravity {
            finite("forces.gravity[0]", g[0])?;
            finite("forces.gravity[1]", g[1])?;
        }
        let beta = d.added_mass();
        if let Some(g) = self.forces.gravity {
            // The largest speed gravity gives: the terminal tau |1 - beta| |g|, or |g| t_end in
            // free fall. Beyond 1e150 the energy <|v|^2> overflows.
            let reach = (1.0 - beta).abs() * g[0].hypot(g[1]) * d.tau.min(self.run.t_end);
            if reach > 1e150 {
                return Err(Error::param(
                    "forces.gravity",
                    format!("{g:?}"),
                    format!(
                        "would accelerate the particles to |v| = {reach:e} (|1 - beta| |g| min(tau, t_end)), \
                         beyond 1e150, where the energy overflows"
                    ),
                ));
            }
        }
        let beta = d.added_mass();
        if d.tau.is_infinite() && beta != 0.0 {
            return Err(Error::param(
                "drag.beta",
                beta,
                "must be 0 when drag.tau = inf: particles without drag fall freely under (1 - beta) g \
                 but sandstir has no integrator for the added-mass force alone; give a finite tau",
            ));
        }
        if self.particles.init == Init::SlowManifold && !(d.tau.is_finite()) {
            return Err(Error::param(
                "particles.init",
                "slow-manifold",
                "needs a finite drag.tau (the slow manifold is v = u + tau (...) to first order in tau)",
            ));
        }
        Ok(())
    }

    fn validate_collisions(&self) -> Result<()> {
        let (restitution, tc, cells) = match &self.collisions {
            CollisionSpec::None {} => return Ok(()),
            CollisionSpec::FixedRate { tau_c, restitution, radius, tc, .. } => {
                positive("collisions.tau_c", *tau_c)?;
                if let Some(r) = radius.value() {
                    positive("collisions.radius", r)?;
                }
                (*restitution, *tc, None)
            }
            CollisionSpec::HardDisk {
                tau_c,
                diameter,
                reference_temperature,
                restitution,
                cells,
                tc,
                ..
            } => {
                match (tau_c, diameter) {
                    (Some(t), None) => positive("collisions.tau_c", *t)?,
                    (None, Some(d)) => positive("collisions.diameter", *d)?,
                    _ => {
                        return Err(Error::Inconsistent(
                            "collisions: the hard-disk model needs exactly one of `tau_c` (mean free \
                             time at the reference temperature) and `diameter`"
                                .into(),
                        ));
                    }
                }
                if let Some(t) = reference_temperature {
                    positive("collisions.reference_temperature", *t)?;
                    if diameter.is_some() {
                        return Err(Error::Inconsistent(
                            "collisions.reference_temperature only applies together with tau_c".into(),
                        ));
                    }
                }
                (*restitution, *tc, cells.value())
            }
            CollisionSpec::Maxwell { tau_c, restitution, cells, tc, .. } => {
                positive("collisions.tau_c", *tau_c)?;
                (*restitution, *tc, cells.value())
            }
        };
        unit("collisions.restitution", restitution)?;
        if let Some(tc) = tc {
            non_negative("collisions.tc", tc)?;
        }
        if let Some(c) = cells
            && (c == 0 || c > 8192)
        {
            return Err(Error::param(
                "collisions.cells",
                c,
                "must lie in [1, 8192] (cells per side; 8192^2 cells already take 0.5 GB of index)",
            ));
        }
        if self.drag.tau == 0.0 {
            return Err(Error::Inconsistent(
                "collisions need particles with a velocity of their own, but drag.tau = 0 makes them \
                 tracers that always move with the fluid; use tau > 0 or collisions.model = \"none\""
                    .into(),
            ));
        }
        Ok(())
    }
}
