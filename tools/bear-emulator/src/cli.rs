//! Command-line options of the emulator binary (clap; parsed here so they can be tested).

use crate::{Device, Faults, Kind, Rule};

/// Parsed options.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Devices on the chain.
    pub devices: Vec<Device>,
    /// Faults.
    pub faults: Faults,
    /// PRNG seed.
    pub seed: u64,
    /// Optional symlink to create to the pty slave.
    pub link: Option<String>,
    /// Initial mode of every actuator (firmware default 0).
    pub mode: u32,
}

/// A BEAR RS-485 chain on a pseudo-terminal: prints the slave path on stdout and runs until
/// killed. A fault RULE is `probability[:id,id,...]`, e.g. `0.1` (every ID) or `1:3,4`.
#[derive(clap::Parser, Debug, Clone, PartialEq)]
#[command(name = "bear-emulator", version, args_override_self = true)]
pub struct Args {
    /// Actuator IDs, comma-separated [default: 1..=10].
    #[arg(long, value_name = "ID,...", value_parser = ids)]
    pub ids: Option<Ids>,
    /// Contact-sensor IDs, comma-separated (toe/heel force in the position/velocity registers)
    /// [default: none].
    #[arg(long, value_name = "ID,...", value_parser = ids, default_value = "", hide_default_value = true)]
    pub sensors: Ids,
    /// Initial mode register of every actuator (0..=3).
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=3), allow_negative_numbers = true)]
    pub mode: u32,
    /// Initial rotor position of actuator ID, rad (repeatable; default 0), e.g. a knee inside
    /// its joint limits.
    #[arg(long, value_name = "ID=RAD", value_parser = position)]
    pub position: Vec<(u8, f64)>,
    /// Also create a symlink PATH -> slave device.
    #[arg(long, value_name = "PATH")]
    pub link: Option<String>,
    /// Fault PRNG seed.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 1,
        allow_negative_numbers = true
    )]
    pub seed: u64,
    /// Fault: IDs that never answer, comma-separated [default: none].
    #[arg(long, value_name = "ID,...", value_parser = ids, default_value = "", hide_default_value = true, help_heading = "Faults")]
    pub missing: Ids,
    /// Fault: dropped replies.
    #[arg(long, value_name = "RULE", value_parser = rule, default_value = "0", help_heading = "Faults")]
    pub drop: Rule,
    /// Fault: replies with a corrupted checksum.
    #[arg(long, value_name = "RULE", value_parser = rule, default_value = "0", help_heading = "Faults")]
    pub corrupt: Rule,
    /// Fault: replies with a wrong ID.
    #[arg(long, value_name = "RULE", value_parser = rule, default_value = "0", help_heading = "Faults")]
    pub wrong_id: Rule,
    /// Fault: late replies (by --delay-us).
    #[arg(long, value_name = "RULE", value_parser = rule, default_value = "0", help_heading = "Faults")]
    pub delay: Rule,
    /// Fault: how late a --delay reply is, µs.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 0,
        help_heading = "Faults",
        allow_negative_numbers = true
    )]
    pub delay_us: u64,
    /// Fault: replies that pause half-way for --stutter-us (delayed bytes inside a frame).
    #[arg(long, value_name = "RULE", value_parser = rule, default_value = "0", help_heading = "Faults")]
    pub stutter: Rule,
    /// Fault: the pause inside a --stutter reply, µs.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 0,
        help_heading = "Faults",
        allow_negative_numbers = true
    )]
    pub stutter_us: u64,
    /// Fault: garbage bytes before replies.
    #[arg(long, value_name = "RULE", value_parser = rule, default_value = "0", help_heading = "Faults")]
    pub garbage: Rule,
    /// Fault: OR BITS (e.g. 0x08) into ID's error byte; repeatable.
    #[arg(long, value_name = "ID:BITS", value_parser = error_bits, help_heading = "Faults")]
    pub error_bits: Vec<(u8, u8)>,
}

/// A comma-separated list of IDs, one option value (an alias, so clap does not take it for a
/// repeated option).
pub type Ids = Vec<u8>;

/// Why the options are inconsistent (each value parsed on its own).
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("{0}")]
pub struct CliError(pub String);

fn ids(s: &str) -> Result<Vec<u8>, String> {
    s.split(',')
        .filter(|x| !x.is_empty())
        .map(|x| parse_u8(x.trim()).ok_or_else(|| format!("'{x}' is not an ID 0..253")))
        .collect()
}

fn parse_u8(s: &str) -> Option<u8> {
    let v = if let Some(h) = s.strip_prefix("0x") {
        u8::from_str_radix(h, 16).ok()?
    } else {
        s.parse().ok()?
    };
    (v <= 0xFD).then_some(v)
}

fn rule(s: &str) -> Result<Rule, String> {
    let (p, list) = s.split_once(':').unwrap_or((s, ""));
    let probability: f64 = p
        .parse()
        .ok()
        .filter(|p: &f64| (0.0..=1.0).contains(p))
        .ok_or_else(|| format!("probability '{p}' must be in 0..=1"))?;
    Ok(Rule {
        probability,
        ids: ids(list)?,
    })
}

fn position(v: &str) -> Result<(u8, f64), String> {
    let (id, rad) = v.split_once('=').ok_or("expected ID=RAD")?;
    let id = parse_u8(id.trim()).ok_or_else(|| format!("bad ID '{id}'"))?;
    let rad: f64 = rad
        .trim()
        .parse()
        .ok()
        .filter(|x: &f64| x.is_finite())
        .ok_or_else(|| format!("bad angle '{rad}'"))?;
    Ok((id, rad))
}

fn error_bits(v: &str) -> Result<(u8, u8), String> {
    let (id, bits) = v.split_once(':').ok_or("expected ID:BITS")?;
    let id = parse_u8(id).ok_or_else(|| format!("bad ID '{id}'"))?;
    let bits = bits
        .strip_prefix("0x")
        .map(|h| u8::from_str_radix(h, 16))
        .unwrap_or_else(|| bits.parse())
        .map_err(|_| format!("bad bits '{bits}'"))?;
    Ok((id, bits & 0x7F))
}

impl Args {
    /// The chain and faults these options describe.
    pub fn options(&self) -> Result<Options, CliError> {
        let act: Vec<u8> = self.ids.clone().unwrap_or_else(|| (1..=10).collect());
        let mut devices = Vec::new();
        for &id in &act {
            let mut d = Device::new(id, Kind::Actuator);
            d.set_cfg(bear::ConfigReg::Mode, bear::RegValue::U32(self.mode));
            devices.push(d);
        }
        for &(id, rad) in &self.position {
            let d = devices
                .iter_mut()
                .find(|d| d.id == id)
                .ok_or_else(|| CliError(format!("--position {id}=…: {id} is not an actuator")))?;
            d.position = rad;
        }
        for &id in &self.sensors {
            if act.contains(&id) {
                return Err(CliError(format!(
                    "ID {id} is both an actuator (--ids) and a sensor (--sensors)"
                )));
            }
            devices.push(Device::new(id, Kind::ContactSensor));
        }
        Ok(Options {
            devices,
            faults: Faults {
                missing: self.missing.clone(),
                drop_reply: self.drop.clone(),
                corrupt_checksum: self.corrupt.clone(),
                wrong_id: self.wrong_id.clone(),
                delay: self.delay.clone(),
                delay_us: self.delay_us,
                stutter: self.stutter.clone(),
                stutter_us: self.stutter_us,
                garbage: self.garbage.clone(),
                error_bits: self.error_bits.clone(),
            },
            seed: self.seed,
            link: self.link.clone(),
            mode: self.mode,
        })
    }
}

/// Parse arguments (without the program name): clap's message for a bad value, or
/// [`Args::options`]' for inconsistent ones.
pub fn parse(args: &[String]) -> Result<Options, CliError> {
    let a = <Args as clap::Parser>::try_parse_from(
        std::iter::once("bear-emulator").chain(args.iter().map(String::as_str)),
    )
    .map_err(|e| CliError(e.to_string()))?;
    a.options()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn parses_faults() {
        let o = parse(&s(&[
            "--ids",
            "1,2,3",
            "--sensors",
            "11",
            "--drop",
            "0.5:2",
            "--error-bits",
            "3:0x08",
            "--missing",
            "2",
            "--error-bits",
            "1:4",
        ]))
        .unwrap();
        assert_eq!(o.devices.len(), 4);
        assert_eq!(
            o.faults.drop_reply,
            Rule {
                probability: 0.5,
                ids: vec![2]
            }
        );
        assert_eq!(o.faults.error_bits, vec![(3, 0x08), (1, 4)]);
        assert_eq!(o.faults.missing, vec![2]);
        assert_eq!(o.faults.corrupt_checksum, Rule::default());
        assert!(parse(&s(&["--drop", "2"])).is_err());
        assert!(parse(&s(&["--bogus"])).is_err());
        assert!(parse(&s(&["--ids", "1", "--sensors", "1"])).is_err());
    }

    #[test]
    fn positions_start_the_named_actuators_there() {
        let o = parse(&s(&[
            "--ids",
            "1,4",
            "--position",
            "4=5.9",
            "--sensors",
            "11",
        ]))
        .unwrap();
        let at = |id| o.devices.iter().find(|d| d.id == id).unwrap().position;
        assert_eq!((at(1), at(4), at(11)), (0.0, 5.9, 0.0));
        for bad in [
            ["--position", "4"],
            ["--position", "4=nan"],
            ["--position", "11=1"],
        ] {
            let e = parse(&s(&["--ids", "1,4", "--sensors", "11", bad[0], bad[1]])).unwrap_err();
            assert!(
                e.0.contains("position") || e.0.contains("11"),
                "{bad:?}: {e}"
            );
        }
    }

    #[test]
    fn defaults_are_ten_actuators_in_mode_0_and_no_faults() {
        let o = parse(&[]).unwrap();
        assert_eq!(o.devices.len(), 10);
        assert_eq!((o.seed, o.mode, o.link), (1, 0, None));
        assert_eq!(o.faults, Faults::default());
    }
}
