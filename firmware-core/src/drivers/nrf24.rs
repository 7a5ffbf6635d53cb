//! An nRF24L01+ radio on `SpiDevice`: the 32-byte payload class the protocol is sized for.
//!
//! The team shares one address and broadcasts without auto-acknowledgement (an ack from every
//! teammate would collide); the radio's own CRC-16 is on as a first filter, and every payload is a
//! fixed 32 bytes: a frame shorter than that is padded with 0x00, which the protocol's COBS
//! framing reads as empty delimiters. The driver never blocks: `transmit` loads the payload and
//! raises CE, and `poll` returns the radio to receive once the payload is out.

use embedded_hal::digital::OutputPin;
use embedded_hal::spi::{Operation, SpiDevice};

/// The payload size this driver configures.
pub const PAYLOAD_LEN: usize = 32;

mod reg {
    pub const CONFIG: u8 = 0x00;
    pub const EN_AA: u8 = 0x01;
    pub const EN_RXADDR: u8 = 0x02;
    pub const SETUP_AW: u8 = 0x03;
    pub const SETUP_RETR: u8 = 0x04;
    pub const RF_CH: u8 = 0x05;
    pub const RF_SETUP: u8 = 0x06;
    pub const STATUS: u8 = 0x07;
    pub const RX_ADDR_P0: u8 = 0x0a;
    pub const TX_ADDR: u8 = 0x10;
    pub const RX_PW_P0: u8 = 0x11;
    pub const FIFO_STATUS: u8 = 0x17;
}

mod cmd {
    pub const W_REGISTER: u8 = 0x20;
    pub const R_RX_PAYLOAD: u8 = 0x61;
    pub const W_TX_PAYLOAD_NOACK: u8 = 0xb0;
    pub const FLUSH_TX: u8 = 0xe1;
    pub const FLUSH_RX: u8 = 0xe2;
    pub const NOP: u8 = 0xff;
}

/// CONFIG: CRC on, 2 bytes, powered up; PRIM_RX is bit 0.
const CONFIG_BASE: u8 = 0b0000_1110;
const PRIM_RX: u8 = 0b0000_0001;
const STATUS_RX_DR: u8 = 1 << 6;
const STATUS_TX_DS: u8 = 1 << 5;
const STATUS_MAX_RT: u8 = 1 << 4;
const FIFO_RX_EMPTY: u8 = 1 << 0;
/// FEATURE bit that allows W_TX_PAYLOAD_NOACK.
const FEATURE: u8 = 0x1d;
const EN_DYN_ACK: u8 = 1 << 0;

/// Radio settings the whole team must share.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Nrf24Config {
    /// RF channel 0-125 (2400 + n MHz).
    pub channel: u8,
    /// The team's 5-byte address.
    pub address: [u8; 5],
    /// RF_SETUP: data rate and power (0x0e = 2 Mbit/s, 0 dBm).
    pub rf_setup: u8,
}

/// A radio error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Nrf24Error<S, P> {
    /// The SPI bus failed.
    Spi(S),
    /// The CE pin failed.
    Pin(P),
    /// Nothing answers like an nRF24L01+ on the bus (a register read back wrong).
    NotFound,
    /// A channel above 125, or a frame longer than 32 bytes.
    InvalidArgument,
}

impl<S: core::fmt::Debug, P: core::fmt::Debug> core::fmt::Display for Nrf24Error<S, P> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Nrf24Error::Spi(e) => write!(f, "SPI error: {e:?}"),
            Nrf24Error::Pin(e) => write!(f, "CE pin error: {e:?}"),
            Nrf24Error::NotFound => f.write_str("no nRF24L01+ answers on the bus"),
            Nrf24Error::InvalidArgument => f.write_str("channel above 125 or frame above 32 bytes"),
        }
    }
}

impl<S: core::fmt::Debug, P: core::fmt::Debug> core::error::Error for Nrf24Error<S, P> {}

/// An nRF24L01+ in broadcast mode.
#[derive(Debug)]
pub struct Nrf24<SPI, CE> {
    spi: SPI,
    ce: CE,
    transmitting: bool,
}

impl<SPI: SpiDevice, CE: OutputPin> Nrf24<SPI, CE> {
    /// Configures the radio and starts listening.
    ///
    /// # Errors
    /// [`Nrf24Error::NotFound`] if the address-width register does not read back, bus errors,
    /// [`Nrf24Error::InvalidArgument`] for a channel above 125.
    pub fn new(
        spi: SPI,
        ce: CE,
        config: &Nrf24Config,
    ) -> Result<Self, Nrf24Error<SPI::Error, CE::Error>> {
        if config.channel > 125 {
            return Err(Nrf24Error::InvalidArgument);
        }
        let mut radio = Self {
            spi,
            ce,
            transmitting: false,
        };
        radio.ce.set_low().map_err(Nrf24Error::Pin)?;
        radio.write_register(reg::SETUP_AW, &[0b11])?; // 5-byte addresses
        if radio.read_register(reg::SETUP_AW)? != 0b11 {
            return Err(Nrf24Error::NotFound);
        }
        radio.write_register(reg::EN_AA, &[0])?;
        radio.write_register(reg::SETUP_RETR, &[0])?;
        radio.write_register(reg::EN_RXADDR, &[1])?;
        radio.write_register(reg::RF_CH, &[config.channel])?;
        radio.write_register(reg::RF_SETUP, &[config.rf_setup])?;
        radio.write_register(reg::RX_ADDR_P0, &config.address)?;
        radio.write_register(reg::TX_ADDR, &config.address)?;
        radio.write_register(reg::RX_PW_P0, &[PAYLOAD_LEN as u8])?;
        radio.write_register(FEATURE, &[EN_DYN_ACK])?;
        radio.command(cmd::FLUSH_RX)?;
        radio.command(cmd::FLUSH_TX)?;
        radio.write_register(reg::STATUS, &[STATUS_RX_DR | STATUS_TX_DS | STATUS_MAX_RT])?;
        radio.listen()?;
        Ok(radio)
    }

    /// Loads `frame` (≤ 32 bytes, padded with 0x00) and sends it; [`Self::poll`] returns to
    /// receive once it is out.
    ///
    /// # Errors
    /// [`Nrf24Error::InvalidArgument`] for a frame above 32 bytes; bus errors.
    pub fn transmit(&mut self, frame: &[u8]) -> Result<(), Nrf24Error<SPI::Error, CE::Error>> {
        let mut payload = [0u8; PAYLOAD_LEN];
        payload
            .get_mut(..frame.len())
            .ok_or(Nrf24Error::InvalidArgument)?
            .copy_from_slice(frame);
        self.ce.set_low().map_err(Nrf24Error::Pin)?;
        self.write_register(reg::CONFIG, &[CONFIG_BASE])?;
        self.spi
            .transaction(&mut [
                Operation::Write(&[cmd::W_TX_PAYLOAD_NOACK]),
                Operation::Write(&payload),
            ])
            .map_err(Nrf24Error::Spi)?;
        self.ce.set_high().map_err(Nrf24Error::Pin)?; // held high ≥ 10 µs: until poll sees TX_DS
        self.transmitting = true;
        Ok(())
    }

    /// Whether a transmission is under way.
    pub fn is_transmitting(&self) -> bool {
        self.transmitting
    }

    /// Finishes a transmission that is out, and reads one received payload into `buf` if there
    /// is one. Returns whether `buf` holds a payload.
    ///
    /// # Errors
    /// Bus errors.
    pub fn poll(
        &mut self,
        buf: &mut [u8; PAYLOAD_LEN],
    ) -> Result<bool, Nrf24Error<SPI::Error, CE::Error>> {
        let status = self.command(cmd::NOP)?;
        if self.transmitting && status & (STATUS_TX_DS | STATUS_MAX_RT) != 0 {
            self.write_register(reg::STATUS, &[STATUS_TX_DS | STATUS_MAX_RT])?;
            self.transmitting = false;
            self.listen()?;
        }
        if self.transmitting {
            return Ok(false);
        }
        if self.read_register(reg::FIFO_STATUS)? & FIFO_RX_EMPTY != 0 {
            return Ok(false);
        }
        self.spi
            .transaction(&mut [Operation::Write(&[cmd::R_RX_PAYLOAD]), Operation::Read(buf)])
            .map_err(Nrf24Error::Spi)?;
        self.write_register(reg::STATUS, &[STATUS_RX_DR])?;
        Ok(true)
    }

    /// The bus and pin back.
    pub fn release(self) -> (SPI, CE) {
        (self.spi, self.ce)
    }

    fn listen(&mut self) -> Result<(), Nrf24Error<SPI::Error, CE::Error>> {
        self.write_register(reg::CONFIG, &[CONFIG_BASE | PRIM_RX])?;
        self.ce.set_high().map_err(Nrf24Error::Pin)
    }

    fn command(&mut self, command: u8) -> Result<u8, Nrf24Error<SPI::Error, CE::Error>> {
        let mut status = [command];
        self.spi
            .transfer_in_place(&mut status)
            .map_err(Nrf24Error::Spi)?;
        Ok(status[0])
    }

    fn write_register(
        &mut self,
        register: u8,
        value: &[u8],
    ) -> Result<(), Nrf24Error<SPI::Error, CE::Error>> {
        self.spi
            .transaction(&mut [
                Operation::Write(&[cmd::W_REGISTER | register]),
                Operation::Write(value),
            ])
            .map_err(Nrf24Error::Spi)
    }

    fn read_register(&mut self, register: u8) -> Result<u8, Nrf24Error<SPI::Error, CE::Error>> {
        let mut value = [0u8];
        self.spi
            .transaction(&mut [Operation::Write(&[register]), Operation::Read(&mut value)])
            .map_err(Nrf24Error::Spi)?;
        Ok(value[0])
    }
}

impl<SPI: SpiDevice, CE: OutputPin> crate::hal::Radio for Nrf24<SPI, CE> {
    type Error = Nrf24Error<SPI::Error, CE::Error>;

    fn transmit(&mut self, frame: &[u8]) -> Result<(), Self::Error> {
        Nrf24::transmit(self, frame)
    }

    fn receive(&mut self, buf: &mut [u8; PAYLOAD_LEN]) -> Result<Option<usize>, Self::Error> {
        Ok(self.poll(buf)?.then_some(PAYLOAD_LEN))
    }
}
