//! `speed-advisor node`: the ROS 2 shell around [`speed_advisor::advisor::Advisor`].
//!
//! It converts messages and time into advisor calls and advice back into messages; all
//! planning is in the library. ros2-client + tokio; QoS set explicitly on every topic
//! (ros2-client's default subscription QoS is best effort, unlike ROS 2's).
//!
//! The select loop only reads, stamps and publishes: the advisor runs on its own thread
//! ([`super::worker`]), fed through a coalescing mailbox, so a long re-plan never holds up
//! the DDS readers or `/clock`. Every input's time is taken when it is received (in
//! simulated time, its stamp when that is within 1 s of `/clock`: [`sim_input_time`]).

use super::display::{DisplayArgs, DisplayFeed, FrameBuilder};
use super::worker::{Mailbox, Worker, STOP_TARGET_BOUND};
use super::WallClock;
use anyhow::{anyhow, Context as _, Result};
use clap::Args;
use futures::StreamExt;
use ros2_client::{
    qos::{Durability, History, WhenFull},
    Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions, QosProfile,
};
use speed_advisor::advisor::{Advice, AdviceStatus, Advisor};
use speed_advisor::map::Powertrain;
use speed_advisor::msgs::{
    Clock, DiagnosticArray, DiagnosticStatus, EnergyPrediction, Float64, Header, KeyValue,
    Odometry, OdometryTracker, SpeedProfile, StopTarget, Time, VehicleState,
};
use speed_advisor::params::resolve_topic;
use speed_advisor::settings::NodeSettings;
use speed_advisor::Vehicle;
use std::path::PathBuf;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// Arguments of `node`.
#[derive(Debug, Args)]
pub struct NodeArgs {
    /// A ROS 2 parameters file (`speed_advisor: ros__parameters: …`).
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
    /// `--ros-args` followed by `-r from:=to`, `-p name:=value`, `--params-file FILE`.
    #[arg(
        trailing_var_arg = true,
        allow_hyphen_values = true,
        value_name = "ROS_ARGS"
    )]
    ros_args: Vec<String>,
    #[command(flatten)]
    display: DisplayArgs,
}

fn qos(reliable: bool, transient_local: bool, depth: usize) -> QosProfile {
    let q = QosProfile::publisher_default().history(History::KeepLast { depth });
    let q = if reliable {
        q.reliability_reliable(WhenFull::DEFAULT)
    } else {
        q.reliability_best_effort()
    };
    q.durability(if transient_local {
        Durability::TransientLocal
    } else {
        Durability::Volatile
    })
}

fn wall_now_s() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// The time of an input received when the node's clock reads `now_s`.
///
/// On the wall clock it is the receive time: a peer's clock is not trusted. In simulated
/// time `/clock` and the inputs come through different DDS readers, in any order, so the
/// last `/clock` sample can be behind a message (sent after a tick not yet read) or ahead
/// of it (a tick read before the message sent just before it). A stamp within
/// [`SIM_STAMP_WINDOW_S`] of the clock, on either side, is therefore the input's time;
/// otherwise (a peer's clock far off, a non-finite stamp) the clock's reading is. Taking
/// the clock in the second case would date an older state at the newer tick, and the
/// re-plan made from it would claim the newer time while the state of that time waits a
/// whole re-plan period.
fn sim_input_time(use_sim_time: bool, now_s: f64, stamp_s: f64) -> f64 {
    if use_sim_time && stamp_s.is_finite() && (stamp_s - now_s).abs() < SIM_STAMP_WINDOW_S {
        stamp_s
    } else {
        now_s
    }
}

/// How far (s) a message's stamp may be from the last `/clock` sample and still be taken
/// as its time, in simulated time.
const SIM_STAMP_WINDOW_S: f64 = 1.0;

fn level(status: AdviceStatus) -> u8 {
    match status {
        AdviceStatus::Optimal
        | AdviceStatus::Converging
        | AdviceStatus::Arrived
        | AdviceStatus::NoTarget => 0,
        AdviceStatus::Stale => 3,
        _ => 1,
    }
}

/// Runs the node until Ctrl-C.
pub fn run(args: &NodeArgs) -> Result<()> {
    let settings = super::load_settings(args.params.as_deref(), &args.ros_args)?;
    let vehicle = Vehicle::load(&settings.vehicle)
        .with_context(|| format!("parameter `vehicle` = {}", settings.vehicle))?;
    let powertrain = Powertrain::load(&settings.map, &vehicle.motor)
        .with_context(|| format!("parameter `map` = {}", settings.map))?;
    let display = args.display.start()?.map(|h| {
        let builder = FrameBuilder::new(vehicle.clone(), powertrain.clone(), &settings.advisor);
        DisplayFeed::new(h, builder)
    });
    let advisor = Advisor::new(vehicle, powertrain, settings.advisor.clone())?;
    // Room for the advice of a few rounds; the worker waits if the loop falls behind.
    let (advice_tx, advice_rx) = tokio::sync::mpsc::channel(64);
    let worker =
        Worker::spawn(advisor, WallClock::start(), advice_tx).context("starting the advisor")?;
    let domain_id: u16 = match std::env::var("ROS_DOMAIN_ID") {
        Ok(s) if !s.trim().is_empty() => s
            .trim()
            .parse()
            .with_context(|| format!("ROS_DOMAIN_ID = {s}"))?,
        _ => 0,
    };
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let served = runtime.block_on(serve(
        settings,
        worker.mailbox(),
        advice_rx,
        domain_id,
        display,
    ));
    // The receiver is gone: the worker stops after the advisor call in progress.
    let stopped = worker.stop();
    served.and(stopped)?;
    eprintln!("speed-advisor node: stopped");
    Ok(())
}

async fn serve(
    settings: NodeSettings,
    mailbox: &Mailbox,
    mut advice_rx: tokio::sync::mpsc::Receiver<Advice>,
    domain_id: u16,
    mut display: Option<DisplayFeed>,
) -> Result<()> {
    let context = Context::with_options(ContextOptions::new().domain_id(domain_id))
        .map_err(|e| anyhow!("DDS: {e:?}"))?;
    let mut node = context
        .new_node(
            NodeName::new(&settings.namespace, &settings.node_name)
                .map_err(|e| anyhow!("node name: {e:?}"))?,
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .map_err(|e| anyhow!("creating the node: {e:?}"))?;
    tokio::spawn(
        node.spinner()
            .map_err(|e| anyhow!("spinner: {e:?}"))?
            .spin(),
    );

    let input_qos = qos(true, false, 10);
    let latched = qos(true, true, 1);
    // Names are resolved here, not by ros2-client, whose relative names under the root
    // namespace come out as `rt//name` (matching nothing).
    let ns = settings.namespace.clone();
    let name = move |n: &str| {
        let full = resolve_topic(&ns, n);
        Name::parse(&full).map_err(|e| anyhow!("topic name `{full}`: {e:?}"))
    };
    let topic = |node: &mut ros2_client::Node, n: &str, pkg: &str, ty: &str, q: &QosProfile| {
        node.create_topic(&name(n)?, MessageTypeName::new(pkg, ty), q)
            .map_err(|e| anyhow!("topic {n}: {e:?}"))
    };
    let t_stop = topic(
        &mut node,
        &settings.stop_target_topic,
        "speed_advisor_msgs",
        "StopTarget",
        &input_qos,
    )?;
    let (state_pkg, state_ty) = if settings.odometry_input {
        ("nav_msgs", "Odometry")
    } else {
        ("speed_advisor_msgs", "VehicleState")
    };
    let t_state = topic(
        &mut node,
        &settings.vehicle_state_topic,
        state_pkg,
        state_ty,
        &input_qos,
    )?;
    let t_profile = topic(
        &mut node,
        &settings.speed_profile_topic,
        "speed_advisor_msgs",
        "SpeedProfile",
        &latched,
    )?;
    let t_energy = topic(
        &mut node,
        &settings.energy_topic,
        "speed_advisor_msgs",
        "EnergyPrediction",
        &latched,
    )?;
    let t_speed = topic(
        &mut node,
        &settings.advised_speed_topic,
        "std_msgs",
        "Float64",
        &input_qos,
    )?;
    let t_diag = topic(
        &mut node,
        "/diagnostics",
        "diagnostic_msgs",
        "DiagnosticArray",
        &input_qos,
    )?;
    let t_clock = topic(
        &mut node,
        "/clock",
        "rosgraph_msgs",
        "Clock",
        &qos(false, false, 1),
    )?;
    fn e<E: std::fmt::Debug>(what: &'static str) -> impl Fn(E) -> anyhow::Error {
        move |err| anyhow!("{what}: {err:?}")
    }
    let sub_stop = node
        .create_subscription::<StopTarget>(&t_stop, Some(input_qos.clone()))
        .map_err(e("subscription"))?;
    // One of the two state subscriptions exists; the other stream stays empty.
    let sub_state = if settings.odometry_input {
        None
    } else {
        Some(
            node.create_subscription::<VehicleState>(&t_state, Some(input_qos.clone()))
                .map_err(e("subscription"))?,
        )
    };
    let sub_odom = if settings.odometry_input {
        Some(
            node.create_subscription::<Odometry>(&t_state, Some(input_qos.clone()))
                .map_err(e("subscription"))?,
        )
    } else {
        None
    };
    let mut odometry = OdometryTracker::default();
    let sub_clock = node
        .create_subscription::<Clock>(&t_clock, None)
        .map_err(e("subscription"))?;
    let pub_profile = node
        .create_publisher::<SpeedProfile>(&t_profile, Some(latched.clone()))
        .map_err(e("publisher"))?;
    let pub_energy = node
        .create_publisher::<EnergyPrediction>(&t_energy, Some(latched.clone()))
        .map_err(e("publisher"))?;
    let pub_speed = node
        .create_publisher::<Float64>(&t_speed, None)
        .map_err(e("publisher"))?;
    let pub_diag = node
        .create_publisher::<DiagnosticArray>(&t_diag, None)
        .map_err(e("publisher"))?;

    eprintln!(
        "speed-advisor node {}{} on ROS_DOMAIN_ID {domain_id}: {} + {} -> {}, {}, {}",
        settings.namespace.trim_end_matches('/'),
        format_args!("/{}", settings.node_name),
        settings.stop_target_topic,
        settings.vehicle_state_topic,
        settings.speed_profile_topic,
        settings.energy_topic,
        settings.advised_speed_topic
    );
    let mut sim_now: Option<f64> = None;
    let now = |sim: Option<f64>| {
        if settings.use_sim_time {
            sim.unwrap_or(0.0)
        } else {
            wall_now_s()
        }
    };
    let now_for =
        |sim: Option<f64>, stamp: f64| sim_input_time(settings.use_sim_time, now(sim), stamp);
    let mut stops = Box::pin(sub_stop.async_stream());
    let mut states = match &sub_state {
        Some(s) => s
            .async_stream()
            .map(|m| m.map(|(msg, _)| msg.to_advisor()))
            .boxed_local(),
        None => futures::stream::pending().boxed_local(),
    };
    let mut odoms = match &sub_odom {
        Some(s) => s.async_stream().boxed_local(),
        None => futures::stream::pending().boxed_local(),
    };
    let mut clocks = Box::pin(sub_clock.async_stream());
    let mut tick = tokio::time::interval(Duration::from_millis(100));
    let mut diag_tick =
        tokio::time::interval(Duration::from_secs_f64(settings.diagnostics_period_s));
    let mut solve_times: Vec<f64> = Vec::new();
    let mut last: Option<Advice> = None;
    let (mut last_stop_at, mut last_state_at) = (f64::NAN, f64::NAN);
    let mut plans = 0u64;
    let mut held_plans = 0u64;
    let ctrl_c = tokio::signal::ctrl_c();
    tokio::pin!(ctrl_c);
    loop {
        // Inputs are stamped here, on receipt, and posted to the worker; advice comes back
        // on `advice_rx`.
        let advice = tokio::select! {
            _ = &mut ctrl_c => break,
            a = advice_rx.recv() => match a {
                Some(a) => Some(a),
                None => return Err(anyhow!("the advisor thread stopped")),
            },
            Some(m) = stops.next() => {
                match m {
                    Ok((msg, _)) => {
                        let target = msg.to_advisor();
                        let t = now_for(sim_now, target.stamp_s);
                        last_stop_at = t;
                        if let Some(d) = display.as_mut() { d.on_stop_target(t, &target); }
                        if let Some(old) = mailbox.post_stop(t, target) {
                            eprintln!(
                                "warn: {STOP_TARGET_BOUND} stop targets waiting for the advisor: dropped the oldest (stop {}, stamp {:.3} s)",
                                old.stop_id, old.stamp_s
                            );
                        }
                    }
                    Err(err) => eprintln!("warn: StopTarget could not be read: {err:?}"),
                }
                None
            }
            Some(m) = states.next() => {
                match m {
                    Ok(state) => {
                        let t = now_for(sim_now, state.stamp_s);
                        last_state_at = t;
                        if let Some(d) = display.as_mut() { d.on_vehicle_state(&state); }
                        mailbox.post_state(t, state);
                    }
                    Err(err) => eprintln!("warn: VehicleState could not be read: {err:?}"),
                }
                None
            }
            Some(m) = odoms.next() => {
                match m {
                    Ok((msg, _)) => {
                        let state = odometry.to_advisor(&msg);
                        let t = now_for(sim_now, state.stamp_s);
                        last_state_at = t;
                        if let Some(d) = display.as_mut() { d.on_vehicle_state(&state); }
                        mailbox.post_state(t, state);
                    }
                    Err(err) => eprintln!("warn: Odometry could not be read: {err:?}"),
                }
                None
            }
            Some(m) = clocks.next() => {
                if let Ok((c, _)) = m {
                    sim_now = Some(c.clock.as_secs_f64());
                }
                None
            }
            _ = tick.tick() => {
                mailbox.post_tick(now(sim_now));
                None
            }
            _ = diag_tick.tick() => {
                let t = now(sim_now);
                let mut sorted = solve_times.clone();
                sorted.sort_by(f64::total_cmp);
                let st = last.as_ref().map_or(AdviceStatus::NoTarget, |a| a.status);
                let kv = |k: &str, v: String| KeyValue { key: k.into(), value: v };
                let diag = DiagnosticArray {
                    header: Header { stamp: Time::from_secs_f64(t), frame_id: settings.frame_id.clone() },
                    status: vec![DiagnosticStatus {
                        level: level(st),
                        name: format!("{}: speed advisor", settings.node_name),
                        message: st.as_str().into(),
                        hardware_id: String::new(),
                        values: vec![
                            kv("status", st.as_str().into()),
                            kv("detail", last.as_ref().map_or(String::new(), |a| a.detail.clone())),
                            kv("plans", plans.to_string()),
                            kv("held_plans", held_plans.to_string()),
                            kv("solve_time_p50_ms", format!("{:.3}", 1e3 * super::percentile(&sorted, 0.5))),
                            kv("solve_time_p99_ms", format!("{:.3}", 1e3 * super::percentile(&sorted, 0.99))),
                            kv("solve_time_max_ms", format!("{:.3}", 1e3 * sorted.last().copied().unwrap_or(0.0))),
                            kv("stop_target_age_s", format!("{:.3}", t - last_stop_at)),
                            kv("vehicle_state_age_s", format!("{:.3}", t - last_state_at)),
                            kv("superseded_states", mailbox.stats().superseded_states.to_string()),
                            kv("dropped_stop_targets", mailbox.stats().dropped_stop_targets.to_string()),
                            kv("display_viewers", display.as_ref().map_or(0, |d| d.handle().viewers()).to_string()),
                        ],
                    }],
                };
                if let Err(err) = pub_diag.publish(diag) {
                    eprintln!("warn: /diagnostics not published: {err:?}");
                }
                None
            }
        };
        let Some(a) = advice else { continue };
        if let Some(d) = display.as_mut() {
            d.on_advice(a.stamp_s, &a);
        }
        if a.status != AdviceStatus::Optimal && a.status != AdviceStatus::Converging {
            eprintln!("{}: {} {}", a.stop_id, a.status.as_str(), a.detail);
        }
        if a.status.has_plan() {
            plans += 1;
            held_plans += u64::from(a.held);
            solve_times.push(a.solve_time.as_secs_f64());
            if solve_times.len() > 1000 {
                solve_times.drain(..500);
            }
        }
        // Statuses without a plan keep the last plan's setpoints out of the message:
        // the message always says what the advice is now.
        let _ = pub_profile.publish(SpeedProfile::from_advice(&a, &settings.frame_id));
        let _ = pub_energy.publish(EnergyPrediction::from_advice(&a, &settings.frame_id));
        let _ = pub_speed.publish(Float64 {
            data: a.advised_speed_mps,
        });
        last = Some(a);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_time_takes_a_stamp_near_the_clock_and_the_clock_otherwise() {
        // A state sent just before a tick that was read first keeps its own time.
        assert_eq!(sim_input_time(true, 20.5, 20.0), 20.0);
        // A state sent after a tick not yet read.
        assert_eq!(sim_input_time(true, 20.0, 20.4), 20.4);
        // A peer clock far off, or no stamp: the clock's reading.
        assert_eq!(sim_input_time(true, 20.0, 25.0), 20.0);
        assert_eq!(sim_input_time(true, 20.0, 10.0), 20.0);
        assert_eq!(sim_input_time(true, 20.0, f64::NAN), 20.0);
        // The wall clock never trusts a stamp.
        assert_eq!(sim_input_time(false, 1.7e9, 1.7e9 - 0.2), 1.7e9);
    }
}
