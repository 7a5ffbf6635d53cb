//! The position-feedback formation protocol of Section 3: shapes (Definition 3,
//! [`Formation`]), the heterogeneous operator (Definition 2, [`Operator`]), the round-robin
//! protocol (eq. 10, eq. 17, [`Protocol`]), travel along waypoints ([`Route`]), switching with
//! the least-squared-travel assignment ([`Hungarian`]), the dependent robots' places in the
//! first formation ([`places`]), and the pure team-level mathematics ([`math`]) that proves and
//! measures it.
//!
//! # The step loop
//!
//! The Controller owns one [`Protocol`] per robot and calls [`Protocol::step`] once per control
//! step with the time, its current estimate and the messages its link accepted; it drives to
//! `target`, stands still while `hold_still`, and encodes and sends `send`:
//!
//! ```
//! use firmware_core::formation::{Formation, Observation, Protocol, ProtocolConfig};
//! use firmware_core::geometry::{Pose, Vec2};
//! use firmware_core::time::{Duration, Instant};
//! use protocol::{Body, Frame, Role, RobotId, Shape, Stamp};
//!
//! // Four robots, one config each (timing the same for all), all starting in a diamond.
//! let diamond = Formation::new(Shape::Diamond, 4, 1.0)?;
//! let mut robots: Vec<(Protocol, Pose)> = (0..4u8)
//!     .map(|i| {
//!         let cfg = ProtocolConfig::new(RobotId(i), Role::Independent, Body::Wheeled)
//!             .with_epsilon(0.5)
//!             .with_period_slots(4);
//!         let mut p = Protocol::new(cfg).unwrap();
//!         p.start_in(&diamond, 0.0, 0.5).unwrap();
//!         (p, Pose::new(3.0 * i as f32, -2.0 * i as f32, 0.0))
//!     })
//!     .collect();
//! let dt = Duration::from_millis(50); // a 20 Hz control step
//! let mut air: Vec<Frame> = Vec::new(); // last step's frames, heard by all
//! for step in 0..600 {
//!     let now = Instant::ZERO + Duration::from_micros(step * dt.micros());
//!     let mut next_air = Vec::new();
//!     for (protocol, pose) in robots.iter_mut() {
//!         let inbox: Vec<_> = air.iter().filter(|f| f.sender != protocol.id()).cloned().collect();
//!         let out = protocol.step(now, &Observation::at(*pose, 0.9), &inbox);
//!         if let (Some(goal), false) = (out.target, out.hold_still) {
//!             // A stand-in for the motion layer: at most 0.5 m/s towards the target.
//!             let d = goal.position() - pose.position();
//!             let step = d * (0.5 * dt.secs_f32() / d.norm().max(0.5 * dt.secs_f32()));
//!             pose.x += step.x;
//!             pose.y += step.y;
//!         }
//!         // The link would stamp each frame with the slot (and authenticate it).
//!         let stamp = Stamp { slot: out.slot, index: 0 };
//!         next_air.extend(out.send.into_iter().map(|message| Frame { sender: out.id, stamp, message }));
//!     }
//!     air = next_air;
//! }
//! // In formation: every robot's position minus its offset is the same centre c.
//! let z: Vec<Vec2> = robots
//!     .iter()
//!     .map(|(p, pose)| pose.position() - diamond.offset(p.place_of(p.id()).unwrap()).unwrap())
//!     .collect();
//! assert!(z.iter().all(|zi| (zi - z[0]).norm() < 0.01), "{z:?}");
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```
//!
//! # Timing
//!
//! Time is cut into **slots** of `slot_length` (T_s), numbered by a team-wide slot counter;
//! `period_slots` (P, normally the team size N) consecutive slots make a **period**
//! (Definition 4), period = slot / P. Slot j = slot mod P of each period belongs to the j-th
//! live robot that holds a formation place, by ascending id (r(t) of eq. 17; slots beyond the
//! live robots are idle). In its own slot a robot **holds still** for the whole slot and, once
//! `settle` has passed (time to stop), **broadcasts** its pose once ([`protocol::PoseBroadcast`](::protocol::PoseBroadcast):
//! its physical estimate, q and α; receivers form x̄_r = (1 + α e^(-q)) x_r from the quantised
//! values, so all compute the same x̄_r). Every other robot, on receiving it, sets its target
//! (eq. 10, with position feedback)
//!
//! x̄_i ← x̄_i + ε((x̄_r - f_r) - (x̄_i - f_i)), x̄_i from its **current** estimate,
//!
//! and drives to the physical target x_i = x̄_i / k_i ([`Factor::invert_point`], with its own
//! current k_i) until the next broadcast: between broadcasts a robot only moves toward its last
//! target. Whether it got there or not does not matter to the update (position feedback), so
//! a slot shorter than the travel only slows convergence. The offsets f are the formation's
//! turned by its heading ψ into the world frame ([`Rotation`]).
//!
//! **Slot length and speeds.** In slot t a receiver must move ε|z_r - z_i| ≤ ε D_t, where D_t is
//! the formation error ([`math::disagreement`]), which shrinks by |1 - ε| per slot. A robot of
//! top speed v covers v (T_s - settle) per slot, so the ideal dynamics of eq. 16 are followed
//! exactly once ε D_t ≤ v_min (T_s - settle); before that, robots reach only part of each step
//! and convergence is slower but still happens (each partial move is a smaller gain). Rules of
//! thumb: settle ≥ the slowest robot's stopping time plus a radio frame (a few ms on an
//! nRF24L01+) plus one control step; T_s a few times settle, and such that
//! v_min (T_s - settle) is about the formation scale. The defaults (T_s = 500 ms, settle =
//! 100 ms) suit the paper's robots (Aibo ≈ 0.15 m/s, Pioneer ≈ 0.5 m/s) at 0.5-1 m spacing.
//! A robot holds still one slot in P, so its average speed is at most v (P - 1)/P.
//!
//! **Slot clock and drift.** Each robot's slot clock runs from its own `Instant`s and is
//! **resynchronised from the pose broadcasts** it receives: a broadcast carries its slot number
//! and is sent `settle` after that slot began, so slot s began no later than (receipt - settle).
//! Latency (the radio, the sender's and the receiver's control steps) only ever makes a frame
//! look late, so a robot moves its clock *forward* to any broadcast that shows the sender ahead
//! of it, ignores one that looks late by less than `settle` (latency), and moves back to one
//! later than that (its own clock is ahead). Resynchronising on every frame instead would let
//! every slot stretch by the latency, team-wide (measured: 10 % at 20 Hz control with 0.5 s
//! slots). So the team follows its fastest clock, and two robots' slot boundaries differ by less
//! than `settle` plus the drift over a few slots (100 ppm over 8 slots of 0.5 s: 0.4 ms).
//! **Tolerance:** boundaries that differ by less than `settle` never give a broadcast outside
//! the slot its receivers believe in; up to `resync_window` slots of disagreement lose no
//! update (broadcasts name their slot, so they are applied whatever the receiver's clock says);
//! a broadcast farther off is dropped, unless a second teammate shows the same jump (a robot
//! whose own clock jumped follows the team; one teammate with a wild clock moves no one). A
//! robot that has heard no broadcast yet adopts the first. The rules, and those that keep one
//! teammate from dragging the formation, are in `protocol::clock` and `protocol::feedback`.
//! **Requirement:** settle > radio latency + 2 control steps (e.g. 100 ms at 20 Hz).
//!
//! # Travelling in formation
//!
//! An independent robot given a [`Route`] ([`Protocol::start_route`], the path of the
//! formation's **centre**, up to [`MAX_WAYPOINTS`](crate::config::MAX_WAYPOINTS) waypoints, at
//! speed v_r) navigates its own centre estimate z_i = x̄_i - f_i along it: once per slot, after
//! the slot's update (or half-way through a slot without one, never in its own slot), it adds to
//! its target a **route step** of length at most d = v_r T_s towards the route point d ahead of
//! z_i's projection on the route. The dependent robots have no route and follow through the
//! protocol, as the paper's dependent robots "use the positions of the independent robots as
//! reference". At the end of the route the step pulls towards the last waypoint, a fixed point
//! every robot converges to, so the team comes to rest there.
//!
//! **The bound.** In the team-level model a slot is the update of eq. 16 followed by route steps
//! of at most d for some robots ([`math::drift`]). Pairwise disagreements shrink by |1 - ε| in
//! the update and grow by at most d in the steps, so D_{t+1} ≤ |1 - ε| D_t + d and
//!
//! D_t ≤ |1 - ε|^t D_0 + d (1 - |1 - ε|^t)/(1 - |1 - ε|) ≤ max(D_0, d / (1 - |1 - ε|)).
//!
//! With ε = 0.2, T_s = 0.5 s and v_r = 0.1 m/s: D_∞ ≤ 0.25 m; with ε = 0.5, 0.1 m. The bound is
//! that of the ideal dynamics, so it holds while every robot can follow its targets: the team
//! moves at **the slowest robot's speed**, v_r ≤ k v_min (1 - settle/T_s) (in steady state every
//! robot moves about d per slot in x̄ space, each slot leaves T_s - settle to move, and a robot
//! of operator factor k covers k times its physical distance in x̄ space); a faster route only
//! lets the independents run ahead until the pull of the protocol holds them back. The team's
//! centre advances more slowly than v_r: over a period the consensus moves the mean z by about
//! nothing, and only the N_ind independents step (not in their own slot), so the centre moves at
//! about v_r (N_ind/N)(P - 1)/P (a little more, measured: broadcasts from the robots ahead pull
//! the mean forward). `tests/tests/formation_travel.rs` measures it on the corridor run's 25 m
//! (4 robots, 2 independent: 0.034 m/s predicted, 0.045 measured, against the paper's
//! 25 m in 100-120 s) and checks the bound at every broadcast.
//!
//! # Real radios and failures
//!
//! - **Loss**: a lost broadcast is no update for that receiver in that slot (its row of the
//!   slot's matrix is the identity row); see [`math`] for what that does to convergence.
//! - **Silence**: a robot not heard (pose, heartbeat or command) for more than K =
//!   `silence_limit` slots drops out of the schedule (the robots after it move up a slot; its
//!   slot becomes idle at the end of the period); its place is kept, so when it is heard again
//!   it rejoins where it was. Heartbeats (every `heartbeat_every` slots, with position and
//!   velocity for avoidance) keep a robot live between its own slots; choose K so that K
//!   consecutive losses are unlikely (K = 8 at 50 % loss: 0.4 %).
//! - **Claims**: a dependent robot (no label, [`RobotId::UNASSIGNED`](::protocol::RobotId)) listens
//!   `listen_slots`, then claims the lowest id it has not heard in use with
//!   [`protocol::SlotClaim`](::protocol::SlotClaim) every slot for `claim_slots` slots; hearing that id in use, or a
//!   claim for it with a lower nonce, sends it back to listening (with a nonce-dependent
//!   back-off); otherwise it takes the id. A robot heard for the first time takes its old place,
//!   or the lowest free one.
//! - **Switching**: [`Protocol::command`] makes a [`protocol::FormationCommand`](::protocol::FormationCommand) effective
//!   `switch_lead` periods ahead; the issuer repeats it every slot until then and every robot
//!   that has it relays it once in its own slot, so the team switches in the same slot even
//!   when frames are lost. A robot that gets it only after the effective period switches at once
//!   (commands only move forward: one older than the formation in force is ignored). Robots in
//!   formation re-send the command in force every `refresh_periods` periods for late joiners.
//!   Custom formations follow their command as [`protocol::FormationOffsets`](::protocol::FormationOffsets), two offsets a frame;
//!   a robot switches when it has them all.
//! - **Assignment** on a switch: the least total squared travel (Hungarian, cost = squared
//!   distance from a robot's old place to a new place, both in the world frame about the
//!   formation's centre). Squared, so that robots moving to their new places together keep
//!   apart: no pair comes closer than 1/√2 of its separation in either formation (CAPT,
//!   Turpin, Michael and Kumar 2014; the two-line proof is in `protocol/switching.rs`).
//!   Its inputs are shared: the formation in force (offsets and heading), which id holds which
//!   place in it, and the new command; so every robot that followed the team computes the same
//!   assignment, bit for bit. The first formation uses the paper's fixed indices (k-th live id
//!   at place k). A robot without that history (it joined after the last switch) infers the
//!   places by the same Hungarian from the x̄ its teammates broadcast: exact for a team in
//!   formation, whose positions are c + f to within a fraction of the spacing.
//!
//! # Cost
//!
//! Per step: a scan of the `MAX_ROBOTS` member table to find the slot's owner, one `expf` for
//! the own factor and one per pose received, a handful of f32 operations per update: O(N),
//! well inside the step budget. The Hungarian (O(N³), with square roots: about 10⁴ operations
//! for N = 8) runs only on a switch.

pub mod assign;
pub mod math;
pub mod operator;
pub mod places;
pub mod protocol;
pub mod route;
pub mod shape;

pub use assign::{AssignError, Hungarian};
pub use math::MathError;
pub use operator::{Factor, Operator, OperatorError};
pub use protocol::{
    CommandError, ConfigError, MAX_SEND, Observation, Output, Protocol, ProtocolConfig,
    ProtocolStats,
};
pub use route::{Route, RouteError};
pub use shape::{Formation, FormationError, Rotation};
