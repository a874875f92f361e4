//! Fixed-length arrays read as exactly that many elements: serde's own `[T; N]` stops after
//! `N` and ignores the rest, so `references = [1, 2, 4]` would read as `[1, 2]` and
//! `desired = [-0.55, 0.80, "z"]` would pass.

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

/// `#[serde(deserialize_with = "exact::array")]`
pub fn array<'de, D, T, const N: usize>(d: D) -> Result<[T; N], D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    Exact::<T, N>::deserialize(d).map(|e| e.0)
}

/// `#[serde(default, deserialize_with = "exact::option")]`
pub fn option<'de, D, T, const N: usize>(d: D) -> Result<Option<[T; N]>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    Option::<Exact<T, N>>::deserialize(d).map(|o| o.map(|e| e.0))
}

/// `#[serde(deserialize_with = "exact::each")]`: a list of fixed-length arrays.
pub fn each<'de, D, T, const N: usize>(d: D) -> Result<Vec<[T; N]>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    Vec::<Exact<T, N>>::deserialize(d).map(|v| v.into_iter().map(|e| e.0).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Deserialize, Debug)]
    struct Probe {
        #[serde(deserialize_with = "array")]
        pair: [f64; 2],
        #[serde(default, deserialize_with = "option")]
        refs: Option<[u32; 2]>,
        #[serde(default, deserialize_with = "each")]
        points: Vec<[f64; 2]>,
    }

    fn read(text: &str) -> Result<Probe, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }

    #[test]
    fn arrays_hold_exactly_their_length_and_type() {
        let p = read("pair = [1.0, 2.0]\nrefs = [3, 4]\npoints = [[0.0, 1.0]]").unwrap();
        assert_eq!(
            (p.pair, p.refs, p.points),
            ([1.0, 2.0], Some([3, 4]), vec![[0.0, 1.0]])
        );
        assert_eq!(read("pair = [1.0, 2.0]").unwrap().refs, None);
        for (text, says) in [
            (
                "pair = [1.0, 2.0, 3.0]",
                "invalid length 3, expected exactly 2 elements",
            ),
            (
                "pair = [1.0]",
                "invalid length 1, expected exactly 2 elements",
            ),
            ("pair = [-0.55, 0.80, \"z\"]", "invalid type"),
            ("pair = [1.0, 2.0]\nrefs = [1, 2, 4]", "invalid length 3"),
            (
                "pair = [1.0, 2.0]\npoints = [[0.0, 1.0, 2.0]]",
                "invalid length 3",
            ),
        ] {
            let e = read(text).unwrap_err();
            assert!(e.contains(says), "{text}: {e}");
        }
    }
}
