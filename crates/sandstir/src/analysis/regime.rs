//! Which of the paper's regimes a scene is in (López & Puglisi; docs/model.md 8), in plain words.
//!
//! The paper's panels are told apart by three comparisons of time scales: the Stokes number
//! St = tau/tau_f (tau_f = 1/lambda, the flow's Lyapunov time), and, with collisions, tau_c
//! against tau_f (does the flow separate neighbours before they collide?) and the restitution r.
//! The thresholds below are order-of-magnitude boundaries between the panels, not sharp
//! transitions.

use crate::scene::{Plan, Scene};

/// Below this Stokes number grains follow the flow almost like tracers (figure 1a: St = 0.07).
const LIGHT: f64 = 0.3;
/// Above this Stokes number inertia dominates (figure 3a: St = 10).
const HEAVY: f64 = 3.0;
/// Restitution above which collisions count as nearly elastic (figure 3b: r = 0.99).
const NEARLY_ELASTIC: f64 = 0.95;

/// A short description of the regime, naming the paper's closest panel.
pub fn describe(scene: &Scene, plan: &Plan) -> String {
    let ts = &plan.timescales;
    let tau = ts.tau;
    if tau == 0.0 {
        return "tracers (tau = 0): the grains move exactly with the fluid; a chaotic flow mixes them \
                uniformly (the limit of figure 1a)"
            .into();
    }
    let Some(tau_f) = ts.tau_f() else {
        return "no Lyapunov time is known for this flow, so the scene cannot be placed among the \
                paper's regimes (they are defined for the chaotic sine flow)"
            .into();
    };
    let st = tau / tau_f;
    let inertia = if st < LIGHT {
        format!("light grains (St = {st:.3} < {LIGHT}) that nearly follow the flow")
    } else if st > HEAVY {
        format!("heavy grains (St = {st:.3} > {HEAVY}) whose inertia lets them slip across the flow")
    } else {
        format!("grains of moderate inertia (St = {st:.3})")
    };
    let (Some(tau_c), Some(r)) = (ts.tau_c, scene.collisions.inelastic().map(|c| c.restitution)) else {
        return if st < LIGHT {
            format!("{inertia}, no collisions: chaotic mixing keeps them homogeneous (like figure 1a)")
        } else if st > HEAVY {
            format!(
                "{inertia}, no collisions: preferential concentration, grains gather where the flow \
                 strains more than it rotates (like figure 3a)"
            )
        } else {
            format!(
                "{inertia}, no collisions: between homogeneous mixing (figure 1a) and preferential concentration (figure 3a)"
            )
        };
    };
    if tau_c > tau_f {
        return format!(
            "{inertia}; collisions are slower than the flow's stretching (tau_c = {tau_c:.3} > \
             1/lambda = {tau_f:.3}), so the flow separates neighbours before they cool each other: \
             homogeneous (like figures 1d and 3d)"
        );
    }
    let fast = format!(
        "collisions are faster than the flow's stretching (tau_c = {tau_c:.3} < 1/lambda = {tau_f:.3})"
    );
    if st <= HEAVY {
        format!(
            "{inertia}; {fast}, so inelastic collisions cool neighbours faster than the flow pulls \
             them apart: clusters form even when collisions are nearly elastic (like figures 1b and 1c, r = {r})"
        )
    } else if r >= NEARLY_ELASTIC {
        format!(
            "{inertia}; {fast} and nearly elastic (r = {r}): collisions scatter the grains and undo \
             the preferential concentration, no aggregation (like figure 3b)"
        )
    } else {
        format!(
            "{inertia}; {fast} and inelastic (r = {r}): clusters form, break and move with the flow \
             (like figure 3c, where the authors' run collapsed); watch for collapse diagnostics"
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Simulation;

    fn regime(name: &str) -> String {
        let sim = Simulation::new(crate::scene::bundled(name).expect("bundled")).expect("builds");
        describe(sim.scene(), sim.plan())
    }

    #[test]
    fn every_paper_panel_lands_in_its_own_regime() {
        for (name, figure) in [
            ("paper/fig1a", "figure 1a"),
            ("paper/fig1b", "figures 1b and 1c"),
            ("paper/fig1c", "figures 1b and 1c"),
            ("paper/fig1d", "figures 1d and 3d"),
            ("paper/fig3a", "figure 3a"),
            ("paper/fig3b", "figure 3b"),
            ("paper/fig3c", "figure 3c"),
            ("paper/fig3d", "figures 1d and 3d"),
        ] {
            let r = regime(name);
            assert!(r.contains(figure), "{name}: {r}");
        }
    }
}
