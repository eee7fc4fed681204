//! A gamepad through gilrs: its events as [`Event`]s in the mapping's terms.

use std::time::{Duration, Instant};

use gilrs::{Axis, Button, EventType, Gilrs};

use crate::keyboard::stop_requested;
use crate::mapping::{PadAxis, PadButton};
use crate::session::{Event, Input};

/// The first connected gamepad.
pub struct Gamepad {
    gilrs: Gilrs,
    name: String,
}

impl Gamepad {
    /// Opens gilrs and picks the first connected gamepad; `Err` says why there is none.
    pub fn open() -> Result<Gamepad, String> {
        let gilrs = Gilrs::new().map_err(|e| format!("gamepad support unavailable: {e}"))?;
        let name = gilrs
            .gamepads()
            .find(|(_, g)| g.is_connected())
            .map(|(_, g)| g.name().to_string())
            .ok_or_else(|| "no gamepad connected".to_string())?;
        Ok(Gamepad { gilrs, name })
    }

    /// The gamepad's name.
    pub fn name(&self) -> &str {
        &self.name
    }
}

fn button(b: Button) -> Option<PadButton> {
    Some(match b {
        Button::South => PadButton::South,
        Button::East => PadButton::East,
        Button::North => PadButton::North,
        Button::West => PadButton::West,
        Button::LeftTrigger => PadButton::LeftShoulder,
        Button::RightTrigger => PadButton::RightShoulder,
        Button::DPadUp => PadButton::DPadUp,
        Button::DPadDown => PadButton::DPadDown,
        Button::DPadLeft => PadButton::DPadLeft,
        Button::DPadRight => PadButton::DPadRight,
        Button::Start => PadButton::Start,
        _ => return None,
    })
}

fn axis(a: Axis) -> Option<PadAxis> {
    Some(match a {
        Axis::LeftStickY => PadAxis::LeftStickY,
        Axis::LeftStickX => PadAxis::LeftStickX,
        Axis::RightStickX => PadAxis::RightStickX,
        _ => return None,
    })
}

impl Input for Gamepad {
    fn poll(&mut self, timeout: Duration) -> Vec<Event> {
        let end = Instant::now() + timeout;
        let mut out = Vec::new();
        loop {
            if stop_requested() {
                out.push(Event::Stop);
                return out;
            }
            while let Some(ev) = self.gilrs.next_event() {
                match ev.event {
                    EventType::ButtonPressed(b, _) => out.extend(button(b).map(Event::Button)),
                    EventType::AxisChanged(a, v, _) => {
                        out.extend(axis(a).map(|a| Event::Axis(a, f64::from(v))))
                    }
                    EventType::Disconnected => {
                        out.push(Event::Error(format!("gamepad {} disconnected", self.name)))
                    }
                    _ => {}
                }
            }
            if !out.is_empty() || Instant::now() >= end {
                return out;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}
