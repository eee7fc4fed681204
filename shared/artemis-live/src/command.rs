//! Operator requests from Foxglove: what a client may publish, parsed strictly, and the queue
//! that hands them to the supervisor.
//!
//! The bridge never publishes `artemis/operator_command` itself: the supervisor is its one
//! publisher (10 Hz, the union of every field set). A client's set-point goes to the supervisor
//! over its control socket as an `artemis command` would (`Request::Command`), so the
//! controller clamps it and the supervisor judges the controller's status exactly as for
//! `artemis command`, and `artemis status` shows it. A re-arm goes as `artemis rearm` does, and
//! only with `"confirm": "rearm"` in the message.

use artemis_msgs::SetpointField;
use artemis_operator::protocol::{Request, Response, Setpoint};
use artemis_operator::setpoint::{get, put, validate};
use std::collections::VecDeque;
use std::sync::{Condvar, Mutex};
use std::time::Duration;

/// What a client asked for.
#[derive(Debug, Clone, PartialEq)]
pub enum ClientRequest {
    /// Update these set-point fields (and the mode level), as `artemis command` does.
    Setpoint(Setpoint),
    /// Re-arm safety with this mode request (`stand`, `passive` or `none`), as `artemis rearm`.
    Rearm {
        /// Mode requested with the re-arm.
        mode: String,
    },
}

impl ClientRequest {
    /// The request to the supervisor.
    pub fn to_request(&self) -> Request {
        match self {
            ClientRequest::Setpoint(sp) => Request::Command {
                setpoint: sp.clone(),
            },
            ClientRequest::Rearm { mode } => Request::Rearm { mode: mode.clone() },
        }
    }

    /// One-line JSON of the request, for reports.
    pub fn to_json(&self) -> String {
        serde_json::to_string(&self.to_request()).unwrap_or_default()
    }
}

/// The word a re-arm message must carry in `confirm`.
pub const REARM_CONFIRMATION: &str = "rearm";

/// Parses a message a client published on `topic` (JSON). Every key must be known, every number
/// finite, a mode one of `artemis command --mode`'s; anything else is refused with a reason
/// naming the topic and the key.
pub fn parse(topic: &str, payload: &[u8]) -> Result<ClientRequest, String> {
    let v: serde_json::Value =
        serde_json::from_slice(payload).map_err(|e| format!("{topic}: not JSON ({e})"))?;
    let obj = v
        .as_object()
        .ok_or_else(|| format!("{topic}: expected a JSON object"))?;
    if topic == crate::SETPOINT_TOPIC {
        let mut sp = Setpoint::default();
        for (k, val) in obj {
            if k == "mode" {
                let m = val
                    .as_str()
                    .ok_or_else(|| format!("{topic}: mode: expected a string"))?;
                sp.mode = Some(m.to_ascii_lowercase());
                continue;
            }
            let f = SetpointField::ALL
                .into_iter()
                .find(|f| f.name() == k)
                .ok_or_else(|| {
                    format!(
                        "{topic}: unknown key {k:?} (mode, {})",
                        SetpointField::ALL.map(|f| f.name()).join(", ")
                    )
                })?;
            let x = val
                .as_f64()
                .ok_or_else(|| format!("{topic}: {k}: expected a number"))?;
            put(&mut sp, f, Some(x));
        }
        validate(&sp).map_err(|e| format!("{topic}: {e}"))?;
        if sp == Setpoint::default() {
            return Err(format!("{topic}: sets nothing"));
        }
        Ok(ClientRequest::Setpoint(sp))
    } else if topic == crate::REARM_TOPIC {
        for k in obj.keys() {
            if k != "confirm" && k != "mode" {
                return Err(format!("{topic}: unknown key {k:?} (confirm, mode)"));
            }
        }
        if obj.get("confirm").and_then(|c| c.as_str()) != Some(REARM_CONFIRMATION) {
            return Err(format!(
                "{topic}: a re-arm needs \"confirm\": \"{REARM_CONFIRMATION}\"; nothing sent"
            ));
        }
        let mode = match obj.get("mode") {
            None => "stand".to_string(),
            Some(m) => m
                .as_str()
                .filter(|m| ["stand", "passive", "none"].contains(m))
                .ok_or_else(|| format!("{topic}: mode: one of \"stand\", \"passive\", \"none\""))?
                .to_string(),
        };
        Ok(ClientRequest::Rearm { mode })
    } else {
        Err(format!(
            "{topic}: not a command topic (publish on {} or {})",
            crate::SETPOINT_TOPIC,
            crate::REARM_TOPIC
        ))
    }
}

/// Later fields (and a later mode) win.
fn merge(into: &mut Setpoint, new: &Setpoint) {
    for f in SetpointField::ALL {
        if let Some(v) = get(new, f) {
            put(into, f, Some(v));
        }
    }
    if new.mode.is_some() {
        into.mode = new.mode.clone();
    }
}

/// Requests waiting for the supervisor, in arrival order. Set-points arriving while the previous
/// one waits (a Publish panel at 10 Hz, the supervisor taking up to 1.5 s to judge one) merge
/// into one, so nothing piles up and the latest value of every field is sent.
#[derive(Debug, Default)]
pub struct CommandQueue {
    q: Mutex<VecDeque<ClientRequest>>,
    ready: Condvar,
}

/// Requests the queue holds at most (only re-arms can add up; set-points merge).
pub const QUEUE_LEN: usize = 8;

impl CommandQueue {
    /// Adds a request; refused when [`QUEUE_LEN`] are waiting.
    pub fn push(&self, r: ClientRequest) -> Result<(), String> {
        let mut q = self.q.lock().unwrap_or_else(|e| e.into_inner());
        if let (Some(ClientRequest::Setpoint(last)), ClientRequest::Setpoint(new)) =
            (q.back_mut(), &r)
        {
            merge(last, new);
        } else if q.len() >= QUEUE_LEN {
            return Err(format!(
                "{QUEUE_LEN} requests are waiting for the supervisor; dropped"
            ));
        } else {
            q.push_back(r);
        }
        self.ready.notify_one();
        Ok(())
    }

    /// The oldest request, waiting up to `timeout` for one.
    pub fn pop(&self, timeout: Duration) -> Option<ClientRequest> {
        let q = self.q.lock().unwrap_or_else(|e| e.into_inner());
        let (mut q, _) = self
            .ready
            .wait_timeout_while(q, timeout, |q| q.is_empty())
            .unwrap_or_else(|e| e.into_inner());
        q.pop_front()
    }
}

/// What became of one request: published on
/// [`COMMAND_REPORT_TOPIC`](crate::COMMAND_REPORT_TOPIC) and shown as a status.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The request (JSON).
    pub request: String,
    /// The supervisor accepted it and the controller took it up (clamped fields included).
    pub ok: bool,
    /// The supervisor's message, or why it could not be sent.
    pub message: String,
    /// The full answer of the supervisor, if there was one.
    pub response: Option<Response>,
}

impl Outcome {
    /// The report as JSON (the report topic's payload).
    pub fn to_json(&self) -> String {
        // An empty object, not null, without an answer: one type per field for Foxglove.
        let command = self
            .response
            .as_ref()
            .and_then(|r| r.command.as_ref())
            .and_then(|c| serde_json::to_value(c).ok())
            .unwrap_or_else(|| serde_json::json!({}));
        serde_json::json!({
            "request": self.request,
            "ok": self.ok,
            "message": self.message,
            "command": command,
        })
        .to_string()
    }

    /// One status line for the Foxglove notification: the message plus what `artemis command`
    /// prints (set-point in force, clamped fields, a refused mode).
    pub fn status_text(&self) -> String {
        let mut s = format!("operator request {}: {}", self.request, self.message);
        if let Some(c) = self.response.as_ref().and_then(|r| r.command.as_ref()) {
            let details = artemis_operator::client::format_command_report(c);
            if !details.is_empty() {
                s += "\n";
                s += details.trim_end();
            }
        }
        s
    }
}

/// Sends `r` to the supervisor in `run_dir` and waits for its answer (at most `timeout`).
pub fn send(run_dir: &std::path::Path, r: &ClientRequest, timeout: Duration) -> Outcome {
    let request = r.to_json();
    match artemis_operator::client::request(run_dir, &r.to_request(), timeout) {
        Ok(resp) => Outcome {
            request,
            ok: resp.ok,
            message: resp.message.clone(),
            response: Some(resp),
        },
        Err(e) => Outcome {
            request,
            ok: false,
            message: e,
            response: None,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{REARM_TOPIC, SETPOINT_TOPIC};

    fn sp(json: &str) -> Result<ClientRequest, String> {
        parse(SETPOINT_TOPIC, json.as_bytes())
    }

    #[test]
    fn a_set_point_takes_the_fields_of_artemis_command() {
        let r = sp(r#"{"mode": "Walk", "vx": 0.3, "yaw_rate": 0.2, "com_height": 0.8}"#).unwrap();
        let ClientRequest::Setpoint(s) = &r else {
            panic!("{r:?}")
        };
        assert_eq!(s.mode.as_deref(), Some("walk"));
        assert_eq!(
            (s.vx, s.yaw_rate, s.com_height),
            (Some(0.3), Some(0.2), Some(0.8))
        );
        assert_eq!((s.vy, s.pitch), (None, None));
        assert_eq!(
            r.to_request(),
            Request::Command {
                setpoint: s.clone()
            }
        );
        // Integers are numbers too.
        assert!(sp(r#"{"vx": 1}"#).is_ok());
    }

    #[test]
    fn bad_set_points_are_refused_naming_topic_and_key() {
        let e = sp(r#"{"vX": 0.3}"#).unwrap_err();
        assert!(e.starts_with(SETPOINT_TOPIC) && e.contains("\"vX\""), "{e}");
        let e = sp(r#"{"vx": "fast"}"#).unwrap_err();
        assert!(e.contains("vx: expected a number"), "{e}");
        let e = sp(r#"{"mode": "hover"}"#).unwrap_err();
        assert!(e.contains("unknown mode"), "{e}");
        assert!(sp("[1, 2]").unwrap_err().contains("JSON object"));
        assert!(sp("{").unwrap_err().contains("not JSON"));
        assert!(sp("{}").unwrap_err().contains("sets nothing"));
        // JSON has no NaN; a huge exponent overflows to inf, which must not get through.
        assert!(sp(r#"{"pitch": 1e999}"#).is_err());
        let e = parse("/elsewhere", b"{}").unwrap_err();
        assert!(e.contains("not a command topic"), "{e}");
    }

    #[test]
    fn a_rearm_needs_the_explicit_confirmation() {
        let r = |j: &str| parse(REARM_TOPIC, j.as_bytes());
        assert!(r("{}").unwrap_err().contains("confirm"));
        assert!(r(r#"{"confirm": true}"#).is_err());
        assert!(r(r#"{"confirm": "yes"}"#).is_err());
        assert_eq!(
            r(r#"{"confirm": "rearm"}"#).unwrap(),
            ClientRequest::Rearm {
                mode: "stand".into()
            }
        );
        assert_eq!(
            r(r#"{"confirm": "rearm", "mode": "passive"}"#)
                .unwrap()
                .to_request(),
            Request::Rearm {
                mode: "passive".into()
            }
        );
        assert!(r(r#"{"confirm": "rearm", "mode": "walk"}"#).is_err());
        assert!(r(r#"{"confirm": "rearm", "force": 1}"#).is_err());
    }

    #[test]
    fn queued_set_points_merge_and_rearms_keep_their_place() {
        let q = CommandQueue::default();
        let s = |j: &str| sp(j).unwrap();
        q.push(s(r#"{"mode": "balance", "vx": 0.1}"#)).unwrap();
        q.push(s(r#"{"vx": 0.2, "pitch": 0.05}"#)).unwrap();
        q.push(ClientRequest::Rearm {
            mode: "stand".into(),
        })
        .unwrap();
        q.push(s(r#"{"vy": 0.1}"#)).unwrap();
        let t = Duration::from_millis(1);
        let Some(ClientRequest::Setpoint(a)) = q.pop(t) else {
            panic!()
        };
        assert_eq!(a.mode.as_deref(), Some("balance"));
        assert_eq!((a.vx, a.pitch), (Some(0.2), Some(0.05)));
        assert!(matches!(q.pop(t), Some(ClientRequest::Rearm { .. })));
        assert!(matches!(q.pop(t), Some(ClientRequest::Setpoint(b)) if b.vy == Some(0.1)));
        assert_eq!(q.pop(t), None);
        // Re-arms do not merge; the queue is bounded.
        for _ in 0..QUEUE_LEN {
            q.push(ClientRequest::Rearm {
                mode: "none".into(),
            })
            .unwrap();
        }
        assert!(
            q.push(ClientRequest::Rearm {
                mode: "none".into()
            })
            .is_err()
        );
    }

    #[test]
    fn without_a_supervisor_the_outcome_says_so() {
        let dir = std::env::temp_dir().join(format!("artemis-live-nosup-{}", std::process::id()));
        let o = send(
            &dir,
            &ClientRequest::Rearm {
                mode: "stand".into(),
            },
            Duration::from_millis(200),
        );
        assert!(!o.ok);
        assert!(
            o.message.contains("no supervisor is running"),
            "{}",
            o.message
        );
        let v: serde_json::Value = serde_json::from_str(&o.to_json()).unwrap();
        assert_eq!(v["ok"], false);
        assert!(v["command"].is_object());
        assert!(v["request"].as_str().unwrap().contains("rearm"));
    }
}
