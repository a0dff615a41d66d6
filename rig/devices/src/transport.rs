//! The byte streams drivers run over: a real serial port (tokio-serial,
//! without libudev), a pseudo-terminal pair for the emulators and for tests,
//! or any in-process pipe (`tokio::io::duplex`), which needs nothing here.

use thiserror::Error;
use tokio::io::{AsyncRead, AsyncWrite};
use tokio_serial::{SerialPortBuilderExt, SerialStream};

/// Anything a driver can talk over.
pub trait ByteStream: AsyncRead + AsyncWrite + Unpin + Send {}
impl<T: AsyncRead + AsyncWrite + Unpin + Send> ByteStream for T {}

/// A stream of any kind, boxed, so one driver type serves every transport.
pub type BoxedStream = Box<dyn ByteStream>;

/// A port that could not be opened.
#[derive(Debug, Error)]
#[error("serial port {port}: {reason}{hint}")]
pub struct TransportError {
    /// The port's path.
    pub port: String,
    /// What went wrong, lower case.
    pub reason: String,
    /// What to do about it, if known.
    pub hint: &'static str,
}

/// Baud rates the lab's radios and basestations use.
pub const COMMON_BAUDS: &[u32] = &[9600, 19200, 38400, 57600, 115200, 230400];

/// Open `port` at `baud`, 8N1, no flow control. Needs a tokio runtime.
pub fn open_serial(port: &str, baud: u32) -> Result<SerialStream, TransportError> {
    tokio_serial::new(port, baud)
        .data_bits(tokio_serial::DataBits::Eight)
        .parity(tokio_serial::Parity::None)
        .stop_bits(tokio_serial::StopBits::One)
        .flow_control(tokio_serial::FlowControl::None)
        .open_native_async()
        .map_err(|e| describe(port, e))
}

fn describe(port: &str, e: tokio_serial::Error) -> TransportError {
    use tokio_serial::ErrorKind;
    let hint = match e.kind {
        ErrorKind::NoDevice | ErrorKind::Io(std::io::ErrorKind::NotFound) => {
            " (is it plugged in? list ports with: ls /dev/ttyUSB* /dev/ttyACM*)"
        }
        ErrorKind::Io(std::io::ErrorKind::PermissionDenied) => {
            " (add your user to the dialout group: sudo usermod -aG dialout $USER, then log in again)"
        }
        ErrorKind::InvalidInput => {
            " (check the baud rate: the lab's radios use 57600 or 230400, a DSP6001 controller 19200)"
        }
        _ => "",
    };
    let reason = match e.kind {
        ErrorKind::Io(std::io::ErrorKind::NotFound) => "no such device".to_string(),
        ErrorKind::Io(std::io::ErrorKind::PermissionDenied) => "permission denied".to_string(),
        _ => e.description.to_lowercase(),
    };
    TransportError {
        port: port.to_string(),
        reason,
        hint,
    }
}

/// Both ends of a fresh pseudo-terminal, in raw mode.
pub struct PtyPair {
    /// The end an emulator serves on.
    pub master: SerialStream,
    /// The other end, held open so clients may come and go.
    pub slave: SerialStream,
    /// The path a client opens, like a serial port.
    pub path: String,
}

/// Make a pseudo-terminal pair. Needs a tokio runtime.
pub fn pty_pair() -> Result<PtyPair, TransportError> {
    let (master, slave) = SerialStream::pair().map_err(|e| describe("(new pseudo-terminal)", e))?;
    let path = tokio_serial::SerialPort::name(&slave).ok_or_else(|| TransportError {
        port: "(new pseudo-terminal)".into(),
        reason: "the system gave no path for it".into(),
        hint: "",
    })?;
    Ok(PtyPair {
        master,
        slave,
        path,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::io::{AsyncReadExt, AsyncWriteExt};

    #[tokio::test]
    async fn missing_port_names_itself_and_gives_a_hint() {
        let e = open_serial("/dev/rig-no-such-port", 57600)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("serial port /dev/rig-no-such-port: "), "{e}");
        assert!(e.contains("plugged in"), "{e}");
    }

    #[tokio::test]
    async fn pty_pair_carries_bytes_to_a_client_that_opens_its_path() {
        let mut pair = pty_pair().unwrap();
        let mut client = open_serial(&pair.path, 57600).unwrap();
        client.write_all(&[0x7E, 0x00, 0x11]).await.unwrap();
        let mut got = [0u8; 3];
        pair.master.read_exact(&mut got).await.unwrap();
        assert_eq!(got, [0x7E, 0x00, 0x11], "raw mode: no byte is translated");
        pair.master.write_all(b"\r\n\x13").await.unwrap();
        let mut back = [0u8; 3];
        client.read_exact(&mut back).await.unwrap();
        assert_eq!(&back, b"\r\n\x13");
    }
}
