//! The AT registers of an emulated 802.15.4 XBee (Series 1): what a host
//! library reads when it opens the radio (digi-xbee reads `AP`, `HV`, `VR`,
//! `SH`, `SL`, `MY`, `NI`), the common settings, and writes kept for the
//! session. Used by `radio` for the host's radio (local AT) and the robot's
//! (remote AT). Values and their sources: `docs/xbee-registers.md`.

use rig_wire::at::status;
use rig_wire::xbee::ApiMode;
use std::collections::BTreeMap;

/// Upper 32 bits of every Digi radio's serial number (its OUI).
pub const DIGI_SERIAL_HIGH: u32 = 0x0013_A200;

/// The baud code `BD` reads for a rate: 0–7 for the standard ones, the
/// rate itself for another (a Series 1 keeps a non-standard rate so).
pub fn baud_code(baud: u32) -> u32 {
    const STANDARD: [u32; 8] = [1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200];
    STANDARD
        .iter()
        .position(|&b| b == baud)
        .map_or(baud, |i| i as u32)
}

/// One radio's registers.
#[derive(Debug, Clone)]
pub struct Registers {
    values: BTreeMap<[u8; 2], Vec<u8>>,
    queued: Vec<([u8; 2], Vec<u8>)>,
}

/// Most bytes `NI` holds.
const NODE_ID_MAX: usize = 20;

impl Registers {
    /// A Series 1 radio with 16-bit address `my`, in `mode`, on a line of
    /// `baud`, called `node_id`.
    pub fn new(my: u16, mode: ApiMode, baud: u32, node_id: &str) -> Self {
        let serial_low = 0x4000_0000 | u32::from(my);
        let mut values = BTreeMap::new();
        let mut set = |k: &[u8; 2], v: Vec<u8>| {
            values.insert(*k, v);
        };
        set(b"AP", vec![mode.number()]);
        // XBee Series 1 hardware, 802.15.4 firmware 10EF.
        set(b"HV", vec![0x17, 0x44]);
        set(b"VR", vec![0x10, 0xEF]);
        set(b"SH", DIGI_SERIAL_HIGH.to_be_bytes().to_vec());
        set(b"SL", serial_low.to_be_bytes().to_vec());
        set(b"MY", my.to_be_bytes().to_vec());
        let mut ni = node_id.as_bytes().to_vec();
        ni.truncate(NODE_ID_MAX);
        set(b"NI", ni);
        set(b"CH", vec![0x0C]);
        set(b"ID", vec![0x33, 0x32]);
        set(b"BD", baud_code(baud).to_be_bytes().to_vec());
        set(b"CE", vec![0]);
        set(b"MM", vec![0]);
        set(b"PL", vec![4]);
        set(b"DH", vec![0, 0, 0, 0]);
        set(b"DL", vec![0, 0, 0, 0]);
        set(b"RR", vec![0]);
        set(b"EE", vec![0]);
        Registers {
            values,
            queued: Vec::new(),
        }
    }

    /// The value of a register.
    pub fn get(&self, command: [u8; 2]) -> Option<&[u8]> {
        self.values.get(&command).map(Vec::as_slice)
    }

    /// The 64-bit serial number, `SH` then `SL`.
    pub fn serial(&self) -> u64 {
        let part = |k: &[u8; 2]| {
            self.get(*k)
                .map_or(0, |v| v.iter().fold(0u64, |a, b| (a << 8) | u64::from(*b)))
        };
        (part(b"SH") << 32) | part(b"SL")
    }

    /// The 16-bit address, `MY`.
    pub fn my(&self) -> u16 {
        self.get(*b"MY")
            .map_or(0, |v| v.iter().fold(0u16, |a, b| (a << 8) | u16::from(*b)))
    }

    /// The API mode `AP` holds, when it is 1 or 2.
    pub fn api_mode(&self) -> Option<ApiMode> {
        self.get(*b"AP")
            .and_then(|v| v.last().copied())
            .and_then(ApiMode::from_number)
    }

    /// Carry out `command` with `parameter` (empty: read). A queued write
    /// waits for `AC` (or the next unqueued command). Returns the status and
    /// the value read.
    pub fn handle(&mut self, command: [u8; 2], parameter: &[u8], queued: bool) -> (u8, Vec<u8>) {
        match &command {
            // Write to flash, apply changes, software reset: nothing to keep
            // beyond the session.
            b"WR" | b"AC" | b"FR" => {
                self.apply_queued();
                return (status::OK, Vec::new());
            }
            _ => {}
        }
        let Some(current) = self.values.get(&command) else {
            return (status::INVALID_COMMAND, Vec::new());
        };
        if parameter.is_empty() {
            if !queued {
                self.apply_queued();
            }
            let value = self.values.get(&command).cloned().unwrap_or_default();
            return (status::OK, value);
        }
        if !valid(&command, parameter, current.len()) {
            return (status::INVALID_PARAMETER, Vec::new());
        }
        if queued {
            self.queued.push((command, parameter.to_vec()));
        } else {
            self.apply_queued();
            self.values.insert(command, parameter.to_vec());
        }
        (status::OK, Vec::new())
    }

    fn apply_queued(&mut self) {
        for (k, v) in std::mem::take(&mut self.queued) {
            self.values.insert(k, v);
        }
    }
}

/// Whether a node identifier (`NI`) is one a module takes: at most 20
/// printable ASCII characters, not starting with a space (the 802.15.4
/// manual's `NI`).
pub fn valid_node_id(id: &[u8]) -> bool {
    id.len() <= NODE_ID_MAX
        && id.iter().all(|b| (0x20..=0x7E).contains(b))
        && id.first() != Some(&b' ')
}

/// Whether `parameter` is a value `command` takes.
fn valid(command: &[u8; 2], parameter: &[u8], width: usize) -> bool {
    let number = || {
        (parameter.len() <= 4).then(|| parameter.iter().fold(0u32, |a, b| (a << 8) | u32::from(*b)))
    };
    let within = |lo: u32, hi: u32| number().is_some_and(|n| (lo..=hi).contains(&n));
    match command {
        b"AP" => within(0, 2),
        b"CH" => within(0x0B, 0x1A),
        b"PL" => within(0, 4),
        b"CE" | b"EE" => within(0, 1),
        b"MM" => within(0, 3),
        b"RR" => within(0, 6),
        // 0–7 are the standard rates; above 0x80 a rate in baud.
        b"BD" => number().is_some_and(|n| n <= 7 || n >= 0x80),
        b"NI" => valid_node_id(parameter),
        // Read-only: hardware, firmware, serial number.
        b"HV" | b"VR" | b"SH" | b"SL" => false,
        _ => parameter.len() <= width,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fresh_radio_reads_as_a_series_1_on_802_15_4() {
        let r = Registers::new(0x0001, ApiMode::Escaped, 57600, "RIG HOST");
        let mut r2 = r.clone();
        assert_eq!(r2.handle(*b"AP", &[], false), (status::OK, vec![2]));
        assert_eq!(r2.handle(*b"HV", &[], false).1[0], 0x17);
        assert_ne!(r2.handle(*b"VR", &[], false).1[0] >> 4, 8);
        assert_eq!(r2.handle(*b"BD", &[], false).1, vec![0, 0, 0, 6]);
        assert_eq!(r.serial(), 0x0013_A200_4000_0001);
        assert_eq!(baud_code(230_400), 230_400);
    }

    #[test]
    fn writes_are_kept_checked_and_queued_ones_wait_for_ac() {
        let mut r = Registers::new(0x0001, ApiMode::Unescaped, 57600, "RIG HOST");
        assert_eq!(r.handle(*b"CH", &[0x0F], false).0, status::OK);
        assert_eq!(r.get(*b"CH"), Some(&[0x0F][..]));
        assert_eq!(
            r.handle(*b"CH", &[0x30], false).0,
            status::INVALID_PARAMETER
        );
        assert_eq!(r.handle(*b"SH", &[1], false).0, status::INVALID_PARAMETER);
        assert_eq!(r.handle(*b"ZZ", &[], false).0, status::INVALID_COMMAND);
        assert_eq!(r.handle(*b"PL", &[2], true).0, status::OK);
        assert_eq!(r.get(*b"PL"), Some(&[4][..]), "queued");
        assert_eq!(r.handle(*b"AC", &[], false).0, status::OK);
        assert_eq!(r.get(*b"PL"), Some(&[2][..]));
        assert_eq!(r.handle(*b"WR", &[], false), (status::OK, vec![]));
    }
}
