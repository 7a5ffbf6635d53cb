//! Arbitrary bytes as a message body, past the MAC (as a buggy or newer teammate could send):
//! decoding never panics, and whatever decodes re-encodes within the size the spec promises and
//! decodes to the same message.
#![no_main]

use libfuzzer_sys::fuzz_target;
use protocol::Message;

fuzz_target!(|data: &[u8]| {
    if let Ok((message, _)) = postcard::take_from_bytes::<Message>(data) {
        let mut buf = [0u8; Message::MAX_BODY_LEN];
        let encoded = postcard::to_slice(&message, &mut buf).expect("fits MAX_BODY_LEN");
        let again: Message = postcard::from_bytes(encoded).expect("re-decodes");
        assert_eq!(again, message);
    }
});
