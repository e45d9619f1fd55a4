//! `[realtime]`: the plant's deadline and safe-fallback policy of `sim-loop --realtime`.

use super::*;
use crate::raw::RawRealtime;
use crate::spec::{
    DEFAULT_DEADLINE_FRACTION, DEFAULT_FALLBACK_DAMPING, DEFAULT_MAX_STALE_PERIODS, RealtimeSpec,
};

/// Largest accepted `max_stale_periods`.
const MAX_STALE_LIMIT: i64 = 1000;

pub(super) fn validate_realtime(
    cx: &mut Ctx<'_>,
    raw: Option<&Spanned<RawRealtime>>,
    model: &ModelOut,
) -> Option<RealtimeSpec> {
    let joints = match &model.spec {
        ModelSpec::Urdf(u) => u.robot.dof(),
        _ => 0,
    };
    let Some(raw) = raw else {
        return Some(RealtimeSpec::defaults(joints));
    };
    let table = raw.span();
    let r = raw.get_ref();
    if joints == 0 {
        cx.err(
            Kind::Conflict,
            &table,
            "realtime",
            "the real-time fallback (gravity compensation plus damping) needs a robot: \
             `[model] kind = \"urdf\"`",
        );
        return None;
    }
    let mut ok = true;
    let max_stale_periods = match &r.max_stale_periods {
        None => DEFAULT_MAX_STALE_PERIODS,
        Some(v) => {
            let x = *v.get_ref();
            if (0..=MAX_STALE_LIMIT).contains(&x) {
                x as usize
            } else {
                cx.err(
                    Kind::Range,
                    &v.span(),
                    "realtime.max_stale_periods",
                    format!("must be an integer in 0..={MAX_STALE_LIMIT}, got {x}"),
                );
                ok = false;
                0
            }
        }
    };
    let deadline_fraction = match &r.deadline_fraction {
        None => DEFAULT_DEADLINE_FRACTION,
        Some(v) => {
            let x = *v.get_ref();
            if x.is_finite() && x > 0.0 && x <= 1.0 {
                x
            } else {
                cx.err(
                    Kind::Range,
                    &v.span(),
                    "realtime.deadline_fraction",
                    format!("must be in (0, 1] (a fraction of the plant step), got {x}"),
                );
                ok = false;
                DEFAULT_DEADLINE_FRACTION
            }
        }
    };
    let damping = match &r.damping {
        None => vec![DEFAULT_FALLBACK_DAMPING; joints],
        Some(v) => match cx.bound(v, joints, "realtime.damping") {
            Some(d) => {
                if let Some(i) = d.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
                    cx.err(
                        Kind::Range,
                        &v.span(),
                        "realtime.damping",
                        format!(
                            "component {i} is {}; a damping gain must be finite and >= 0 (N m s/rad)",
                            d.get(i).copied().unwrap_or(f64::NAN)
                        ),
                    );
                    ok = false;
                }
                d
            }
            None => {
                ok = false;
                Vec::new()
            }
        },
    };
    let fallback = r
        .fallback
        .as_ref()
        .map(|f| *f.get_ref())
        .unwrap_or_default();
    ok.then_some(RealtimeSpec {
        declared: true,
        max_stale_periods,
        fallback,
        damping,
        deadline_fraction,
    })
}
