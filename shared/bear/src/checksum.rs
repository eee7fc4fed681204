//! BEAR checksum (docs/PROTOCOLS.md 1.4): one's complement of the 8-bit sum of ID..last parameter.

/// Checksum over `bytes` (which must start at the ID byte and end at the last parameter or
/// data byte; the 0xFF 0xFF header and the checksum itself are excluded).
#[inline]
pub fn checksum(bytes: &[u8]) -> u8 {
    !bytes.iter().fold(0u8, |acc, b| acc.wrapping_add(*b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ping_vector() {
        // FF FF 01 02 01 FB
        assert_eq!(checksum(&[0x01, 0x02, 0x01]), 0xFB);
    }
}
