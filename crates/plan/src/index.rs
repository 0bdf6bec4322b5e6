//! Row-major index geometry, used at compile time only.

/// Row-major strides of `shape`.
pub(crate) fn strides(shape: &[usize]) -> Vec<usize> {
    let mut s = vec![1; shape.len()];
    for i in (0..shape.len().saturating_sub(1)).rev() {
        s[i] = s[i + 1] * shape[i + 1];
    }
    s
}

/// Calls `f` with every multi-index of `shape`, in row-major order.
pub(crate) fn for_each_index(shape: &[usize], mut f: impl FnMut(&[usize])) {
    if shape.contains(&0) {
        return;
    }
    let mut index = vec![0; shape.len()];
    loop {
        f(&index);
        let mut axis = shape.len();
        loop {
            if axis == 0 {
                return;
            }
            axis -= 1;
            index[axis] += 1;
            if index[axis] < shape[axis] {
                break;
            }
            index[axis] = 0;
        }
    }
}

/// Flat position in `shape` of the output index `index` under numpy
/// broadcasting (shapes aligned at the right, size-1 axes repeated).
pub(crate) fn broadcast_position(index: &[usize], shape: &[usize]) -> usize {
    let offset = index.len() - shape.len();
    let st = strides(shape);
    shape
        .iter()
        .enumerate()
        .map(|(axis, &dim)| {
            if dim == 1 {
                0
            } else {
                index[offset + axis] * st[axis]
            }
        })
        .sum()
}

/// An arena position as stored in index tables; arenas are below 4 G
/// values (checked when allocating).
pub(crate) fn position(p: usize) -> u32 {
    p as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indices_are_visited_in_row_major_order() {
        let mut seen = Vec::new();
        for_each_index(&[2, 3], |i| seen.push(i.to_vec()));
        let flat: Vec<usize> = seen.iter().map(|i| i[0] * 3 + i[1]).collect();
        assert_eq!(flat, (0..6).collect::<Vec<_>>());
        let mut none = 0;
        for_each_index(&[2, 0], |_| none += 1);
        assert_eq!(none, 0);
    }

    #[test]
    fn broadcasting_repeats_unit_axes() {
        assert_eq!(strides(&[2, 3, 4]), [12, 4, 1]);
        // Output index (1, 2, 3) of a [2, 3, 4] result read from [1, 3, 1].
        assert_eq!(broadcast_position(&[1, 2, 3], &[1, 3, 1]), 2);
        assert_eq!(broadcast_position(&[1, 2, 3], &[4]), 3);
    }
}
