//! `[realtime]`: the plant's deadline and safe-fallback policy of `sim-loop --realtime`.

use super::*;
use crate::raw::RawRealtime;
use crate::spec::{
    DEFAULT_DEADLINE_FRACTION, DEFAULT_FALLBACK_DAMPING, DEFAULT_MAX_STALE_PERIODS,
    DEFAULT_RECORDER_NICE, RealtimeSpec, SchedPolicy, SchedulingSpec,
};

/// Largest accepted `max_stale_periods`.
const MAX_STALE_LIMIT: i64 = 1000;
/// Largest accepted CPU number (Linux's `CPU_SETSIZE` is 1024).
const MAX_CORE: i64 = 1023;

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
    let scheduling = validate_scheduling(cx, r);
    ok &= scheduling.is_some();
    ok.then_some(RealtimeSpec {
        declared: true,
        max_stale_periods,
        fallback,
        damping,
        deadline_fraction,
        scheduling: scheduling.unwrap_or_default(),
    })
}

/// An optional integer key in `range`, else a located `OutOfRange` error (`Err(())`).
fn int_in(
    cx: &mut Ctx<'_>,
    v: Option<&Spanned<i64>>,
    field: &str,
    range: std::ops::RangeInclusive<i64>,
    what: &str,
) -> Result<Option<i64>, ()> {
    let Some(v) = v else { return Ok(None) };
    let x = *v.get_ref();
    if range.contains(&x) {
        Ok(Some(x))
    } else {
        cx.err(
            Kind::Range,
            &v.span(),
            field,
            format!(
                "must be an integer in {}..={} ({what}), got {x}",
                range.start(),
                range.end()
            ),
        );
        Err(())
    }
}

/// The OS-scheduling keys of `[realtime]`. Only the file is checked here (ranges, and
/// keys that the policy does not use); whether this machine has the cores and grants
/// the policy is decided when the run starts, and reported, never an error.
fn validate_scheduling(cx: &mut Ctx<'_>, r: &RawRealtime) -> Option<SchedulingSpec> {
    let policy = r
        .scheduling
        .as_ref()
        .map(|p| *p.get_ref())
        .unwrap_or_default();
    let cores = |cx: &mut Ctx<'_>, v: Option<&Spanned<i64>>, field: &str| {
        int_in(
            cx,
            v,
            field,
            0..=MAX_CORE,
            "a CPU number, as in /proc/cpuinfo",
        )
    };
    let plant_core = cores(cx, r.plant_core.as_ref(), "realtime.plant_core");
    let controller_core = cores(cx, r.controller_core.as_ref(), "realtime.controller_core");
    let recorder_core = cores(cx, r.recorder_core.as_ref(), "realtime.recorder_core");
    let prio = |cx: &mut Ctx<'_>, v: Option<&Spanned<i64>>, field: &str| {
        int_in(
            cx,
            v,
            field,
            1..=99,
            "a SCHED_FIFO priority; higher runs first",
        )
    };
    let plant_priority = prio(cx, r.plant_priority.as_ref(), "realtime.plant_priority");
    let controller_priority = prio(
        cx,
        r.controller_priority.as_ref(),
        "realtime.controller_priority",
    );
    let recorder_nice = int_in(
        cx,
        r.recorder_nice.as_ref(),
        "realtime.recorder_nice",
        -20..=19,
        "a nice value; higher yields more",
    );
    let mut ok = true;
    if policy == SchedPolicy::Normal {
        for (v, field) in [
            (&r.plant_priority, "realtime.plant_priority"),
            (&r.controller_priority, "realtime.controller_priority"),
        ] {
            if let Some(v) = v {
                cx.err(
                    Kind::Conflict,
                    &v.span(),
                    field,
                    "is a SCHED_FIFO priority, used only with `scheduling = \"fifo\"` \
                     (the scheduling is \"normal\")",
                );
                ok = false;
            }
        }
    }
    // Cores may be shared: a FIFO plant preempts a FIFO controller of lower priority on
    // its core, and both preempt the time-shared recorder.
    let (Ok(plant_core), Ok(controller_core), Ok(recorder_core)) =
        (plant_core, controller_core, recorder_core)
    else {
        return None;
    };
    let (Ok(pp), Ok(cp), Ok(nice)) = (plant_priority, controller_priority, recorder_nice) else {
        return None;
    };
    let defaults = SchedulingSpec::default();
    let to_u8 = |v: Option<i64>, d: u8| v.and_then(|x| u8::try_from(x).ok()).unwrap_or(d);
    ok.then_some(SchedulingSpec {
        policy,
        plant_core: plant_core.map(|c| c as usize),
        controller_core: controller_core.map(|c| c as usize),
        recorder_core: recorder_core.map(|c| c as usize),
        plant_priority: to_u8(pp, defaults.plant_priority),
        controller_priority: to_u8(cp, defaults.controller_priority),
        recorder_nice: nice.map(|n| n as i32).or(match policy {
            SchedPolicy::Fifo => Some(DEFAULT_RECORDER_NICE),
            SchedPolicy::Normal => None,
        }),
    })
}
