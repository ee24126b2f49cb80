//! [`for_each_column`]: the fields of a struct of numbers (a metrics row) as `(name, f64)`,
//! read through serde without allocating, so that the scalars written follow the struct's
//! fields as metrics.csv's columns do.

use std::fmt;

use serde::ser::{self, Impossible, Serialize, SerializeStruct, Serializer};

/// Calls `each(name, value)` for every field of `row`, in declaration order. Integers are
/// widened to f64 (exactly below 2⁵³).
///
/// # Errors
/// [`NotNumbers`] if `row` is not a struct of numbers.
pub fn for_each_column<T: Serialize>(
    row: &T,
    each: impl FnMut(&'static str, f64),
) -> Result<(), NotNumbers> {
    row.serialize(Fields(each))
}

/// The value serialised was not a struct of numbers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NotNumbers(String);

impl fmt::Display for NotNumbers {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "not a struct of numbers: {}", self.0)
    }
}

impl std::error::Error for NotNumbers {}

impl ser::Error for NotNumbers {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        NotNumbers(msg.to_string())
    }
}

/// The serializer of the struct: hands each field to the closure.
struct Fields<F>(F);

/// The serializer of one field's value: a number, as f64.
struct Number;

/// Serializer methods for what neither serializer accepts.
macro_rules! refuse {
    ($($method:ident($($arg:ty),*)),* $(,)?) => {
        $(fn $method(self, $(_: $arg),*) -> Result<Self::Ok, NotNumbers> {
            Err(NotNumbers(stringify!($method).into()))
        })*
    };
}

macro_rules! refuse_compound {
    () => {
        fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, NotNumbers> {
            Err(NotNumbers("a sequence".into()))
        }
        fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, NotNumbers> {
            Err(NotNumbers("a tuple".into()))
        }
        fn serialize_tuple_struct(
            self,
            _: &'static str,
            _: usize,
        ) -> Result<Self::SerializeTupleStruct, NotNumbers> {
            Err(NotNumbers("a tuple struct".into()))
        }
        fn serialize_tuple_variant(
            self,
            _: &'static str,
            _: u32,
            _: &'static str,
            _: usize,
        ) -> Result<Self::SerializeTupleVariant, NotNumbers> {
            Err(NotNumbers("a tuple variant".into()))
        }
        fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, NotNumbers> {
            Err(NotNumbers("a map".into()))
        }
        fn serialize_struct_variant(
            self,
            _: &'static str,
            _: u32,
            _: &'static str,
            _: usize,
        ) -> Result<Self::SerializeStructVariant, NotNumbers> {
            Err(NotNumbers("a struct variant".into()))
        }
        fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<Self::Ok, NotNumbers> {
            Err(NotNumbers("an option".into()))
        }
        fn serialize_newtype_struct<T: ?Sized + Serialize>(
            self,
            _: &'static str,
            _: &T,
        ) -> Result<Self::Ok, NotNumbers> {
            Err(NotNumbers("a newtype".into()))
        }
        fn serialize_newtype_variant<T: ?Sized + Serialize>(
            self,
            _: &'static str,
            _: u32,
            _: &'static str,
            _: &T,
        ) -> Result<Self::Ok, NotNumbers> {
            Err(NotNumbers("a newtype variant".into()))
        }
        fn serialize_unit_variant(
            self,
            _: &'static str,
            _: u32,
            _: &'static str,
        ) -> Result<Self::Ok, NotNumbers> {
            Err(NotNumbers("a unit variant".into()))
        }
        refuse!(
            serialize_bool(bool),
            serialize_char(char),
            serialize_str(&str),
            serialize_bytes(&[u8]),
            serialize_none(),
            serialize_unit(),
            serialize_unit_struct(&'static str),
        );
    };
}

impl<F: FnMut(&'static str, f64)> Serializer for Fields<F> {
    type Ok = ();
    type Error = NotNumbers;
    type SerializeSeq = Impossible<(), NotNumbers>;
    type SerializeTuple = Impossible<(), NotNumbers>;
    type SerializeTupleStruct = Impossible<(), NotNumbers>;
    type SerializeTupleVariant = Impossible<(), NotNumbers>;
    type SerializeMap = Impossible<(), NotNumbers>;
    type SerializeStruct = Self;
    type SerializeStructVariant = Impossible<(), NotNumbers>;

    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self, NotNumbers> {
        Ok(self)
    }

    refuse!(
        serialize_i8(i8),
        serialize_i16(i16),
        serialize_i32(i32),
        serialize_i64(i64),
        serialize_u8(u8),
        serialize_u16(u16),
        serialize_u32(u32),
        serialize_u64(u64),
        serialize_f32(f32),
        serialize_f64(f64),
    );
    refuse_compound!();
}

impl<F: FnMut(&'static str, f64)> SerializeStruct for Fields<F> {
    type Ok = ();
    type Error = NotNumbers;

    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), NotNumbers> {
        let v = value.serialize(Number)?;
        (self.0)(key, v);
        Ok(())
    }

    fn end(self) -> Result<(), NotNumbers> {
        Ok(())
    }
}

impl Serializer for Number {
    type Ok = f64;
    type Error = NotNumbers;
    type SerializeSeq = Impossible<f64, NotNumbers>;
    type SerializeTuple = Impossible<f64, NotNumbers>;
    type SerializeTupleStruct = Impossible<f64, NotNumbers>;
    type SerializeTupleVariant = Impossible<f64, NotNumbers>;
    type SerializeMap = Impossible<f64, NotNumbers>;
    type SerializeStruct = Impossible<f64, NotNumbers>;
    type SerializeStructVariant = Impossible<f64, NotNumbers>;

    fn serialize_i8(self, v: i8) -> Result<f64, NotNumbers> {
        Ok(f64::from(v))
    }
    fn serialize_i16(self, v: i16) -> Result<f64, NotNumbers> {
        Ok(f64::from(v))
    }
    fn serialize_i32(self, v: i32) -> Result<f64, NotNumbers> {
        Ok(f64::from(v))
    }
    fn serialize_i64(self, v: i64) -> Result<f64, NotNumbers> {
        Ok(v as f64)
    }
    fn serialize_u8(self, v: u8) -> Result<f64, NotNumbers> {
        Ok(f64::from(v))
    }
    fn serialize_u16(self, v: u16) -> Result<f64, NotNumbers> {
        Ok(f64::from(v))
    }
    fn serialize_u32(self, v: u32) -> Result<f64, NotNumbers> {
        Ok(f64::from(v))
    }
    fn serialize_u64(self, v: u64) -> Result<f64, NotNumbers> {
        Ok(v as f64)
    }
    fn serialize_f32(self, v: f32) -> Result<f64, NotNumbers> {
        Ok(f64::from(v))
    }
    fn serialize_f64(self, v: f64) -> Result<f64, NotNumbers> {
        Ok(v)
    }
    fn serialize_struct(
        self,
        name: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStruct, NotNumbers> {
        Err(NotNumbers(format!("a nested struct {name}")))
    }
    refuse_compound!();
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::MetricsRow;

    #[test]
    fn the_columns_are_the_metrics_rows_fields_in_order() {
        let row = MetricsRow {
            iteration: 3,
            env_steps: 2048,
            wall_s: 1.5,
            disc_loss: f64::NAN,
            steps_used_fraction: 0.25,
            ..MetricsRow::default()
        };
        let mut seen = Vec::new();
        for_each_column(&row, |name, v| seen.push((name, v))).unwrap();
        let names: Vec<&str> = seen.iter().map(|(n, _)| *n).collect();
        assert_eq!(names, MetricsRow::columns());
        for ((name, v), (column, json)) in seen.iter().zip(row.fields()) {
            assert_eq!(*name, column);
            match json.as_f64() {
                Some(j) => assert_eq!(*v, j, "{name}"),
                None => assert!(v.is_nan(), "{name}: {v}"),
            }
        }
    }

    #[test]
    fn anything_but_a_struct_of_numbers_is_refused() {
        #[derive(serde::Serialize)]
        struct Named {
            name: &'static str,
        }
        let e = for_each_column(&Named { name: "x" }, |_, _| {}).unwrap_err();
        assert!(e.to_string().contains("serialize_str"), "{e}");
        assert!(for_each_column(&3u32, |_, _| {}).is_err());
    }
}
