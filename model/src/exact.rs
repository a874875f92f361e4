//! Fixed-length arrays read as exactly that many elements: serde's own `[T; N]` stops after
//! `N` and ignores the rest, so `references = [1, 2, 4]` would read as `[1, 2]`.

use serde::de::{Deserialize, Deserializer, Error};

struct Exact<T, const N: usize>([T; N]);

impl<'de, T: Deserialize<'de>, const N: usize> Deserialize<'de> for Exact<T, N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let items: Vec<T> = Vec::deserialize(d)?;
        let len = items.len();
        items
            .try_into()
            .map(Exact)
            .map_err(|_| D::Error::invalid_length(len, &format!("exactly {N} elements").as_str()))
    }
}

/// `#[serde(default, deserialize_with = "exact::option")]`
pub fn option<'de, D, T, const N: usize>(d: D) -> Result<Option<[T; N]>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    Option::<Exact<T, N>>::deserialize(d).map(|o| o.map(|e| e.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Deserialize, Debug)]
    struct Probe {
        #[serde(default, deserialize_with = "option")]
        refs: Option<[u32; 2]>,
    }

    fn read(text: &str) -> Result<Probe, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }

    #[test]
    fn arrays_hold_exactly_their_length_and_type() {
        assert_eq!(read("refs = [3, 4]").unwrap().refs, Some([3, 4]));
        assert_eq!(read("").unwrap().refs, None);
        for (text, says) in [
            (
                "refs = [1, 2, 4]",
                "invalid length 3, expected exactly 2 elements",
            ),
            (
                "refs = [1]",
                "invalid length 1, expected exactly 2 elements",
            ),
            ("refs = [1, \"z\"]", "invalid type"),
        ] {
            let e = read(text).unwrap_err();
            assert!(e.contains(says), "{text}: {e}");
        }
    }
}
