//! Mocked devices for hetform's firmware.
