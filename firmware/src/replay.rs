//! The replay of drone 0's recorded input through its [`Session`], tick by
//! tick, and the report both the image and the host print ([`run`]).

use core::fmt::{self, Write};

use onboard::setpoint::Setpoint;
use protocol::DroneState;

use crate::resolve::{self, Resolve};
use crate::script::Script;
use crate::session::{Cycles, Event, Fnv, Session};

/// Setpoints hashed in the report.
pub const FIRST_SETPOINTS: u32 = 20;

#[derive(Default)]
struct Tally {
    radio: Fnv,
    radio_frames: u32,
    radio_bytes: u64,
    setpoints: Fnv,
    setpoint_count: u32,
    first_setpoint: Option<Setpoint>,
    solve_cycles: Option<u64>,
    max_step_cycles: u64,
}

/// Replays `script` into `s`, then re-solves its QP in flight with `r`
/// ([`resolve::report`]), and writes the report to `out`. Lines that
/// start with `# ` are the platform's own (cycle counts); the others are
/// the same on every platform that computes the same numbers.
pub fn run(
    s: &mut Session,
    r: &mut Resolve,
    script: &Script<'_>,
    out: &mut dyn Write,
    mut cycles: Cycles<'_>,
) -> fmt::Result {
    let mut t = Tally::default();
    let mut records = script.session().peekable();
    writeln!(
        out,
        "replay: {} ticks of {} us, {} records",
        script.ticks,
        script.tick_us,
        script.session().count()
    )?;
    for tick in 0..script.ticks {
        let now_us = u64::from(tick) * u64::from(script.tick_us);
        let mut fed = false;
        while let Some(r) = records.next_if(|r| r.tick == tick) {
            step_counted(s, now_us, r.bytes, out, &mut t, &mut cycles)?;
            fed = true;
        }
        if !fed {
            step_counted(s, now_us, &[], out, &mut t, &mut cycles)?;
        }
    }
    report_session(s, &t, out)?;
    if let Some(c) = t.solve_cycles {
        writeln!(out, "# solve poll: {c} cycles")?;
    }
    writeln!(out, "# longest poll: {} cycles", t.max_step_cycles)?;
    replay_bad_input(s, script, out)?;
    resolve::report(s, r, out, &mut cycles)?;
    writeln!(out, "end of replay")
}

fn step_counted(
    s: &mut Session,
    now_us: u64,
    bytes: &[u8],
    out: &mut dyn Write,
    t: &mut Tally,
    cycles: &mut Cycles<'_>,
) -> fmt::Result {
    let start = cycles.as_mut().map_or(0, |c| c());
    let mut solved = false;
    let mut result = Ok(());
    s.step(now_us, bytes, &mut |e| match e {
        Event::Radio { frame, .. } => {
            t.radio.bytes(frame);
            t.radio_frames += 1;
            t.radio_bytes += frame.len() as u64;
        }
        Event::State { from, to } => {
            solved |= from == DroneState::Planning;
            result = result.and(writeln!(
                out,
                "t {}.{:03} s: {from:?} -> {to:?}",
                now_us / 1_000_000,
                now_us / 1_000 % 1_000
            ));
        }
        Event::Setpoint(sp) => {
            if t.setpoint_count < FIRST_SETPOINTS {
                hash_setpoint(&mut t.setpoints, &sp);
                t.first_setpoint.get_or_insert(sp);
            }
            t.setpoint_count += 1;
        }
    });
    let spent = cycles.as_mut().map_or(0, |c| c()).wrapping_sub(start);
    t.max_step_cycles = t.max_step_cycles.max(spent);
    if solved && cycles.is_some() {
        t.solve_cycles = Some(spent);
    }
    result
}

fn hash_setpoint(h: &mut Fnv, sp: &Setpoint) {
    h.f64(sp.t);
    for x in sp
        .position
        .iter()
        .chain(&sp.velocity)
        .chain(&sp.acceleration)
    {
        h.f64(*x);
    }
}

fn report_session(s: &Session, t: &Tally, out: &mut dyn Write) -> fmt::Result {
    let node = &s.node;
    writeln!(out, "state {:?}, plan {:08x}", node.state(), node.plan_id())?;
    let sol = node.solver().solver().solution();
    let stats = node.stats();
    let objective = stats.solve.map_or(f64::NAN, |r| r.objective);
    writeln!(
        out,
        "qp: status {}, iterations {}, objective {objective} ({:016x})",
        sol.status,
        sol.iterations,
        objective.to_bits()
    )?;
    if let Some(tl) = node.timeline() {
        let mut h = Fnv::default();
        tl.waypoints
            .points()
            .iter()
            .flatten()
            .for_each(|&x| h.f64(x));
        writeln!(out, "waypoints: {} fnv {h}", tl.waypoints.len())?;
        let mut h = Fnv::default();
        tl.intervals
            .codes()
            .iter()
            .for_each(|c| h.bytes(&c.to_le_bytes()));
        writeln!(
            out,
            "committed intervals: {} digest {:08x} fnv {h}, total {} s",
            tl.intervals.len(),
            tl.intervals.digest(),
            tl.intervals.total()
        )?;
    } else {
        writeln!(out, "waypoints: none (no agreed timeline)")?;
    }
    let n = t.setpoint_count.min(FIRST_SETPOINTS);
    writeln!(out, "first {n} setpoints: fnv {}", t.setpoints)?;
    if let Some(sp) = t.first_setpoint {
        writeln!(out, "first setpoint: t {} position {:?}", sp.t, sp.position)?;
    }
    writeln!(
        out,
        "setpoints {}, radio out {} frames {} bytes fnv {}",
        t.setpoint_count, t.radio_frames, t.radio_bytes, t.radio
    )?;
    let neg = stats.negotiation;
    writeln!(
        out,
        "node: messages in {} out {}, negotiation {neg:?}",
        stats.messages_in, stats.messages_out
    )?;
    link_line(s, out)
}

fn link_line(s: &Session, out: &mut dyn Write) -> fmt::Result {
    let l = s.link.stats();
    writeln!(
        out,
        "link: frames in {} rejected {} bytes in {}, inbox overflow {}, encode errors {}",
        l.frames_in, l.rejected_in, l.bytes_in, s.inbox_overflow, s.encode_errors
    )
}

/// Feeds each corrupted sequence on its own tick after the session and
/// reports what the link accepted and rejected, and why.
fn replay_bad_input(s: &mut Session, script: &Script<'_>, out: &mut dyn Write) -> fmt::Result {
    let messages_before = s.node.stats().messages_in;
    for (i, (label, bytes)) in script.bad_input().enumerate() {
        let tick = u64::from(script.ticks) + i as u64;
        let before = s.link.stats();
        s.step(tick * u64::from(script.tick_us), bytes, &mut |_| {});
        let after = s.link.stats();
        writeln!(
            out,
            "bad input {}: {} bytes, accepted {}, rejected {}, last error {:?}",
            char::from(label),
            bytes.len(),
            after.frames_in - before.frames_in,
            after.rejected_in - before.rejected_in,
            s.link.last_error()
        )?;
    }
    writeln!(
        out,
        "after bad input: state {:?}, messages in +{}",
        s.node.state(),
        s.node.stats().messages_in - messages_before
    )?;
    link_line(s, out)
}
