//! The batch's output buffers, owned: sized by [`OUTPUT_FIELDS`] and checked before anything is
//! allocated (`crate::memory`), lent to [`simulate_insertion_batch`](super::simulate_insertion_batch)
//! as [`InsertionBuffers`], then handed out field by field with the shape of its array.

use crate::error::Result;
use crate::memory::{check_request, zeroed};

use super::{
    Dtype, InsertionBuffers, N_F64_FIELDS, N_U8_FIELDS, N_U32_FIELDS, OUTPUT_FIELDS, OutputField,
};

/// One field's values, by its element type.
#[derive(Debug, Clone, PartialEq)]
pub enum FieldValues {
    /// A [`Dtype::F64`] field.
    F64(Vec<f64>),
    /// A [`Dtype::U32`] field.
    U32(Vec<u32>),
    /// A [`Dtype::U8`] field.
    U8(Vec<u8>),
}

/// One field's values, borrowed (see [`InsertionOutputs::fields`]).
#[derive(Debug, Clone, Copy)]
pub enum FieldView<'a> {
    /// A `float64` field.
    F64(&'a [f64]),
    /// A `uint32` field.
    U32(&'a [u32]),
    /// A `uint8` field.
    U8(&'a [u8]),
}

/// The outputs of a batch of `N` cases with `S` samples (0: only the per-case summaries) and
/// `P` phases: every field of [`OUTPUT_FIELDS`], zeroed, row-major.
#[derive(Debug)]
pub struct InsertionOutputs {
    n_cases: usize,
    n_samples: usize,
    n_phases: usize,
    f64s: [Vec<f64>; N_F64_FIELDS],
    u32s: [Vec<u32>; N_U32_FIELDS],
    u8s: [Vec<u8>; N_U8_FIELDS],
}

impl InsertionOutputs {
    /// Allocates the outputs of `n_cases` cases with `n_samples` samples each (the grid's
    /// `n_samples()`, or 0 for the summaries alone) and `n_phases` phases (the commands'). A
    /// request whose size overflows, that exceeds the machine's memory, or that the allocator
    /// refuses is an [`Error::Memory`](crate::Error::Memory), found before anything is allocated
    /// (but for the allocator's refusal).
    pub fn try_new(n_cases: usize, n_samples: usize, n_phases: usize) -> Result<Self> {
        let dims: Vec<Vec<usize>> = OUTPUT_FIELDS
            .iter()
            .map(|f| field_dims(f, n_cases, n_samples, n_phases))
            .collect();
        check_request(
            "simulate_insertion",
            OUTPUT_FIELDS
                .iter()
                .zip(&dims)
                .map(|(f, d)| (f.name, d.as_slice(), f.dtype.size())),
        )?;
        Ok(Self {
            n_cases,
            n_samples,
            n_phases,
            f64s: zeroed_fields(Dtype::F64, &dims)?,
            u32s: zeroed_fields(Dtype::U32, &dims)?,
            u8s: zeroed_fields(Dtype::U8, &dims)?,
        })
    }

    /// The buffers, to write the batch into.
    pub fn buffers(&mut self) -> InsertionBuffers<'_> {
        InsertionBuffers::from_columns((
            self.f64s.each_mut().map(Vec::as_mut_slice),
            self.u32s.each_mut().map(Vec::as_mut_slice),
            self.u8s.each_mut().map(Vec::as_mut_slice),
        ))
    }

    /// Every field in [`OUTPUT_FIELDS`] order, borrowed: its entry and its values (row-major,
    /// `(N, ...per case)`), to read a batch without taking the outputs apart.
    pub fn fields(&self) -> impl Iterator<Item = (OutputField, FieldView<'_>)> {
        let mut f64s = self.f64s.iter().map(|v| FieldView::F64(v));
        let mut u32s = self.u32s.iter().map(|v| FieldView::U32(v));
        let mut u8s = self.u8s.iter().map(|v| FieldView::U8(v));
        OUTPUT_FIELDS.into_iter().map(move |f| {
            let view = match f.dtype {
                Dtype::F64 => f64s.next(),
                Dtype::U32 => u32s.next(),
                Dtype::U8 => u8s.next(),
            };
            (f, view.unwrap_or_else(|| unreachable!("by the table")))
        })
    }

    /// Every field in [`OUTPUT_FIELDS`] order: its entry, the shape of its array
    /// (`(N, ...per case)`, row-major) and its values.
    pub fn into_fields(self) -> impl Iterator<Item = (OutputField, Vec<usize>, FieldValues)> {
        let (n, s, p) = (self.n_cases, self.n_samples, self.n_phases);
        let mut f64s = self.f64s.into_iter().map(FieldValues::F64);
        let mut u32s = self.u32s.into_iter().map(FieldValues::U32);
        let mut u8s = self.u8s.into_iter().map(FieldValues::U8);
        OUTPUT_FIELDS.into_iter().map(move |f| {
            let column = match f.dtype {
                Dtype::F64 => f64s.next(),
                Dtype::U32 => u32s.next(),
                Dtype::U8 => u8s.next(),
            };
            let column = column.unwrap_or_else(|| unreachable!("by the table"));
            (f, field_dims(&f, n, s, p), column)
        })
    }
}

/// The table's `K` fields of `dtype`, zeroed, each of its shape in `dims` (all the fields').
fn zeroed_fields<T: Copy + Default, const K: usize>(
    dtype: Dtype,
    dims: &[Vec<usize>],
) -> Result<[Vec<T>; K]> {
    let fields: Vec<Vec<T>> = OUTPUT_FIELDS
        .iter()
        .zip(dims)
        .filter(|(f, _)| f.dtype == dtype)
        .map(|(f, d)| zeroed(f.name, d))
        .collect::<Result<_>>()?;
    Ok(fields
        .try_into()
        .unwrap_or_else(|_| unreachable!("the table has K fields of the dtype")))
}

/// The shape of a field's array: `n` cases, each of the field's shape per case.
fn field_dims(f: &OutputField, n: usize, samples: usize, phases: usize) -> Vec<usize> {
    let mut d = vec![n];
    d.extend(f.per_case.dims(samples, phases));
    d
}

#[cfg(test)]
mod tests {
    use super::super::PerCase;
    use super::*;
    use crate::Error;

    #[test]
    fn each_field_is_sized_by_the_table() {
        let (n, s, p) = (3, 5, 2);
        let mut out = InsertionOutputs::try_new(n, s, p).unwrap();
        let lens = out.buffers().lens();
        for ((f, dims, column), len) in out.into_fields().zip(lens) {
            let want = n * f.per_case.len(s, p).unwrap();
            let (dtype, values) = match &column {
                FieldValues::F64(v) => (Dtype::F64, v.len()),
                FieldValues::U32(v) => (Dtype::U32, v.len()),
                FieldValues::U8(v) => (Dtype::U8, v.len()),
            };
            assert_eq!((dtype, values, len), (f.dtype, want, want), "{}", f.name);
            assert_eq!(dims.iter().product::<usize>(), want, "{}", f.name);
            let per_case = match f.per_case {
                PerCase::SampleVector => vec![n, s, 3],
                PerCase::Sample => vec![n, s],
                PerCase::PhaseKinds => vec![n, p, super::super::N_KINDS],
                PerCase::Scalar => vec![n],
            };
            assert_eq!(dims, per_case, "{}", f.name);
        }
    }

    #[test]
    fn the_view_reads_what_the_buffers_hold_field_by_field() {
        let mut out = InsertionOutputs::try_new(2, 3, 1).unwrap();
        let b = out.buffers();
        b.depth[4] = 0.25;
        b.steps[1] = 7;
        b.status[0] = 3;
        let seen: Vec<(&str, f64)> = out
            .fields()
            .map(|(f, v)| {
                let sum = match v {
                    FieldView::F64(a) => a.iter().sum(),
                    FieldView::U32(a) => a.iter().map(|&x| f64::from(x)).sum(),
                    FieldView::U8(a) => a.iter().map(|&x| f64::from(x)).sum(),
                };
                (f.name, sum)
            })
            .filter(|&(_, sum)| sum != 0.0)
            .collect();
        assert_eq!(seen, [("depth", 0.25), ("steps", 7.0), ("status", 3.0)]);
        let names: Vec<&str> = out.fields().map(|(f, _)| f.name).collect();
        assert_eq!(names, OUTPUT_FIELDS.map(|f| f.name));
    }

    #[test]
    fn the_summaries_alone_have_empty_samples() {
        let mut out = InsertionOutputs::try_new(4, 0, 1).unwrap();
        assert!(out.buffers().depth.is_empty());
        assert_eq!(out.buffers().status.len(), 4);
    }

    #[test]
    fn an_overflowing_request_is_an_error_not_a_panic() {
        for (n, s, p) in [
            (usize::MAX, 1, 1),
            (1 << 40, 1 << 40, 1),
            (2, 1, usize::MAX),
        ] {
            let err = InsertionOutputs::try_new(n, s, p).unwrap_err();
            let Error::Memory { what, message } = &err else {
                panic!("{err:?}")
            };
            assert_eq!(what, "simulate_insertion", "{message}");
            assert!(message.contains("cannot be allocated"), "{message}");
        }
    }
}
