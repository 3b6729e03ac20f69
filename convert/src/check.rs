//! Checked decoding of flattened arrays: every length and index is validated
//! so a hostile or corrupt message yields an error, never a panic.

use polycube_mesh::Vec3;

use crate::error::ConversionError;

/// `values` as indices below `bound`.
pub fn indices(field: &str, values: &[u64], bound: usize) -> Result<Vec<usize>, ConversionError> {
    values
        .iter()
        .enumerate()
        .map(|(i, &v)| index(field, i, v, bound))
        .collect()
}

/// One index below `bound`.
pub fn index(
    field: &str,
    position: usize,
    value: u64,
    bound: usize,
) -> Result<usize, ConversionError> {
    match usize::try_from(value) {
        Ok(v) if v < bound => Ok(v),
        _ => Err(ConversionError::invalid(
            field,
            format!("entry {position} is {value}, out of range (must be below {bound})"),
        )),
    }
}

/// `values` in records of `N` indices below `bound`.
pub fn records<const N: usize>(
    field: &str,
    values: &[u64],
    bound: usize,
) -> Result<Vec<[usize; N]>, ConversionError> {
    if !values.len().is_multiple_of(N) {
        return Err(ConversionError::invalid(
            field,
            format!("has {} entries, not a multiple of {N}", values.len()),
        ));
    }
    let flat = indices(field, values, bound)?;
    Ok(flat
        .chunks_exact(N)
        .map(|c| {
            let mut r = [0; N];
            r.copy_from_slice(c);
            r
        })
        .collect())
}

/// Refuses a length other than `expected`, naming what the length must match.
pub fn length(
    field: &str,
    found: usize,
    expected: usize,
    what: &str,
) -> Result<(), ConversionError> {
    if found == expected {
        Ok(())
    } else {
        Err(ConversionError::invalid(
            field,
            format!("has {found} entries, expected {expected} ({what})"),
        ))
    }
}

/// Refuses a list that is not strictly ascending.
pub fn strictly_ascending(field: &str, values: &[usize]) -> Result<(), ConversionError> {
    match values.windows(2).position(|w| w[0] >= w[1]) {
        None => Ok(()),
        Some(i) => Err(ConversionError::invalid(
            field,
            format!(
                "must be strictly ascending, but entry {} is {} after {}",
                i + 1,
                values[i + 1],
                values[i]
            ),
        )),
    }
}

/// `values` as finite 3-vectors.
pub fn vec3s(field: &str, values: &[f64]) -> Result<Vec<Vec3>, ConversionError> {
    Ok(finite_records::<3>(field, values)?
        .into_iter()
        .map(|[x, y, z]| Vec3::new(x, y, z))
        .collect())
}

/// `values` in records of `N` finite numbers.
pub fn finite_records<const N: usize>(
    field: &str,
    values: &[f64],
) -> Result<Vec<[f64; N]>, ConversionError> {
    if !values.len().is_multiple_of(N) {
        return Err(ConversionError::invalid(
            field,
            format!("has {} entries, not a multiple of {N}", values.len()),
        ));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(ConversionError::invalid(
            field,
            format!("entry {i} is {}, not a finite number", values[i]),
        ));
    }
    Ok(values
        .chunks_exact(N)
        .map(|c| {
            let mut r = [0.0; N];
            r.copy_from_slice(c);
            r
        })
        .collect())
}

/// Flattens index records for encoding.
pub fn flatten_indices<const N: usize>(records: &[[usize; N]]) -> Vec<u64> {
    records
        .iter()
        .flat_map(|r| r.iter().map(|&v| v as u64))
        .collect()
}

/// Flattens 3-vectors for encoding.
pub fn flatten_vec3s(points: &[Vec3]) -> Vec<f64> {
    points.iter().flat_map(|p| [p.x, p.y, p.z]).collect()
}

/// Widens indices for encoding.
pub fn widen(values: &[usize]) -> Vec<u64> {
    values.iter().map(|&v| v as u64).collect()
}
