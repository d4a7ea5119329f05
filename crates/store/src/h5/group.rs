//! Groups: typed attributes and 1-D datasets, their units and dimension scales.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use hdf5::types::VarLenUnicode;
use serde::{Serialize, de::DeserializeOwned};

use super::error::H5Error;
use super::scales;
use crate::units::Quantity;

/// Suffix of the string attribute that holds the unit of a numeric attribute: `omega` has
/// its unit in `omega_units` ([`crate::units`]).
pub const UNITS_SUFFIX: &str = "_units";

/// The root group as its own handle: a clone of the file's handle would keep the file open
/// past [`super::H5Writer::commit`]'s close.
pub(super) fn open_root(file: &hdf5::File, path: &Path) -> Result<H5Group, H5Error> {
    let group = file.group("/").map_err(|source| H5Error::Hdf5 {
        op: "opening group",
        file: path.to_owned(),
        object: "/".into(),
        source,
    })?;
    Ok(H5Group {
        group,
        file: path.to_owned(),
        path: "/".into(),
    })
}

/// A group of an open file, with typed setters (while writing) and getters. Errors name the
/// file and the object path (`/group/dataset`, attributes as `/group@name`).
#[derive(Debug, Clone)]
pub struct H5Group {
    group: hdf5::Group,
    file: PathBuf,
    path: String,
}

impl H5Group {
    /// The group's path inside the file (`/`, `/profiles/radial`).
    pub fn path(&self) -> &str {
        &self.path
    }

    fn child(&self, name: &str) -> String {
        if self.path == "/" {
            format!("/{name}")
        } else {
            format!("{}/{name}", self.path)
        }
    }

    fn attr_path(&self, name: &str) -> String {
        format!("{}@{name}", self.path)
    }

    fn hdf5_err(&self, op: &'static str, object: String) -> impl FnOnce(hdf5::Error) -> H5Error + '_ {
        move |source| H5Error::Hdf5 {
            op,
            file: self.file.clone(),
            object,
            source,
        }
    }

    fn invalid(&self, object: String, message: impl Into<String>) -> H5Error {
        H5Error::Invalid {
            file: self.file.clone(),
            object,
            message: message.into(),
        }
    }

    fn check_name(&self, name: &str) -> Result<(), H5Error> {
        if name.is_empty() || name.contains('/') || name == "." {
            return Err(self.invalid(self.child(name), "object names must be non-empty and contain no `/`"));
        }
        Ok(())
    }

    /// Creates the subgroup `name` (a single path component).
    pub fn create_group(&self, name: &str) -> Result<H5Group, H5Error> {
        self.check_name(name)?;
        let path = self.child(name);
        let group = self.group.create_group(name).map_err(self.hdf5_err("creating group", path.clone()))?;
        Ok(H5Group {
            group,
            file: self.file.clone(),
            path,
        })
    }

    /// Opens the subgroup `name`.
    pub fn group(&self, name: &str) -> Result<H5Group, H5Error> {
        let path = self.child(name);
        if !self.has(name) {
            return Err(self.invalid(path, "no such group"));
        }
        let group = self.group.group(name).map_err(self.hdf5_err("opening group", path.clone()))?;
        Ok(H5Group {
            group,
            file: self.file.clone(),
            path,
        })
    }

    /// True when a member (group or dataset) `name` exists.
    pub fn has(&self, name: &str) -> bool {
        !name.is_empty() && !name.contains('/') && self.group.link_exists(name)
    }

    /// True when the attribute `name` exists.
    pub fn has_attr(&self, name: &str) -> bool {
        self.group.attr_names().map(|n| n.iter().any(|a| a == name)).unwrap_or(false)
    }

    /// Names of the attributes, in HDF5's order (by name).
    pub fn attr_names(&self) -> Result<Vec<String>, H5Error> {
        let mut names = self.group.attr_names().map_err(self.hdf5_err("listing attributes of", self.path.clone()))?;
        names.sort();
        Ok(names)
    }

    /// Names of the members (groups and datasets), in HDF5's order (by name).
    pub fn member_names(&self) -> Result<Vec<String>, H5Error> {
        self.group.member_names().map_err(self.hdf5_err("listing members of", self.path.clone()))
    }

    fn set_scalar<T: hdf5::H5Type>(&self, name: &str, value: &T) -> Result<(), H5Error> {
        let object = self.attr_path(name);
        let attr = self
            .group
            .new_attr::<T>()
            .shape(())
            .create(name)
            .map_err(self.hdf5_err("creating attribute", object.clone()))?;
        attr.write_scalar(value).map_err(self.hdf5_err("writing attribute", object))
    }

    fn get_scalar<T: hdf5::H5Type>(&self, name: &str) -> Result<T, H5Error> {
        let object = self.attr_path(name);
        if !self.has_attr(name) {
            return Err(self.invalid(object, "no such attribute"));
        }
        let attr = self.group.attr(name).map_err(self.hdf5_err("opening attribute", object.clone()))?;
        attr.read_scalar::<T>().map_err(self.hdf5_err("reading attribute", object))
    }

    /// Writes the scalar `f64` attribute `name` (NaN and infinities kept bit for bit).
    pub fn set_f64(&self, name: &str, value: f64) -> Result<(), H5Error> {
        self.set_scalar(name, &value)
    }

    /// Writes the scalar `u64` attribute `name`.
    pub fn set_u64(&self, name: &str, value: u64) -> Result<(), H5Error> {
        self.set_scalar(name, &value)
    }

    /// Writes the scalar `i64` attribute `name`.
    pub fn set_i64(&self, name: &str, value: i64) -> Result<(), H5Error> {
        self.set_scalar(name, &value)
    }

    /// Writes the scalar boolean attribute `name` (HDF5 enum `FALSE`/`TRUE`).
    pub fn set_bool(&self, name: &str, value: bool) -> Result<(), H5Error> {
        self.set_scalar(name, &value)
    }

    /// Writes the variable-length UTF-8 string attribute `name`; `value` must not contain NUL.
    pub fn set_str(&self, name: &str, value: &str) -> Result<(), H5Error> {
        let v = VarLenUnicode::from_str(value).map_err(|e| self.invalid(self.attr_path(name), format!("not storable as an HDF5 string: {e}")))?;
        self.set_scalar(name, &v)
    }

    /// Writes `value` as JSON into the string attribute `name`.
    ///
    /// JSON has no NaN or infinity (serde_json writes `null`): keep non-finite numbers in
    /// typed attributes, not here.
    pub fn set_json<T: Serialize + ?Sized>(&self, name: &str, value: &T) -> Result<(), H5Error> {
        let text = serde_json::to_string(value).map_err(|source| H5Error::Json {
            file: self.file.clone(),
            object: self.attr_path(name),
            source,
        })?;
        self.set_str(name, &text)
    }

    /// Writes the `f64` attribute `name` and its unit as the string attribute `name_units`.
    pub fn set_f64_in(&self, name: &str, value: f64, q: &Quantity) -> Result<(), H5Error> {
        self.set_f64(name, value)?;
        self.set_str(&format!("{name}{UNITS_SUFFIX}"), q.units)
    }

    /// Writes the `u64` attribute `name` and its unit as the string attribute `name_units`.
    pub fn set_u64_in(&self, name: &str, value: u64, q: &Quantity) -> Result<(), H5Error> {
        self.set_u64(name, value)?;
        self.set_str(&format!("{name}{UNITS_SUFFIX}"), q.units)
    }

    /// Writes the list of strings `values` as a 1-D string attribute `name` (h5py reads an
    /// array of `str`; an empty list is an attribute of length 0).
    pub fn set_strs<S: AsRef<str>>(&self, name: &str, values: &[S]) -> Result<(), H5Error> {
        let object = self.attr_path(name);
        let v = values
            .iter()
            .map(|s| VarLenUnicode::from_str(s.as_ref()).map_err(|e| self.invalid(object.clone(), format!("not storable as an HDF5 string: {e}"))))
            .collect::<Result<Vec<_>, _>>()?;
        let attr = self
            .group
            .new_attr::<VarLenUnicode>()
            .shape([v.len()])
            .create(name)
            .map_err(self.hdf5_err("creating attribute", object.clone()))?;
        if !v.is_empty() {
            attr.write_raw(&v).map_err(self.hdf5_err("writing attribute", object))?;
        }
        Ok(())
    }

    /// True when the attribute `name` is a scalar (not an array).
    pub fn attr_is_scalar(&self, name: &str) -> Result<bool, H5Error> {
        let object = self.attr_path(name);
        let attr = self.group.attr(name).map_err(self.hdf5_err("opening attribute", object))?;
        Ok(attr.ndim() == 0)
    }

    /// True when the attribute `name` holds numbers (floating-point or integer; booleans
    /// and strings are not).
    pub fn attr_is_number(&self, name: &str) -> Result<bool, H5Error> {
        use hdf5::types::TypeDescriptor as TD;
        let object = self.attr_path(name);
        let attr = self.group.attr(name).map_err(self.hdf5_err("opening attribute", object.clone()))?;
        let td = attr
            .dtype()
            .and_then(|t| t.to_descriptor())
            .map_err(self.hdf5_err("reading the type of", object))?;
        Ok(matches!(td, TD::Float(_) | TD::Integer(_) | TD::Unsigned(_)))
    }

    /// Reads the list of strings `name`: a 1-D string attribute ([`H5Group::set_strs`]), or,
    /// as files written before lists were arrays hold it, a string attribute with a JSON list.
    pub fn get_strs(&self, name: &str) -> Result<Vec<String>, H5Error> {
        let object = self.attr_path(name);
        if !self.has_attr(name) {
            return Err(self.invalid(object, "no such attribute"));
        }
        let attr = self.group.attr(name).map_err(self.hdf5_err("opening attribute", object.clone()))?;
        if attr.ndim() == 0 {
            return self.get_json(name);
        }
        if attr.size() == 0 {
            return Ok(Vec::new());
        }
        let v = attr.read_raw::<VarLenUnicode>().map_err(self.hdf5_err("reading attribute", object))?;
        Ok(v.iter().map(|s| s.as_str().to_owned()).collect())
    }

    /// Reads the scalar `f64` attribute `name`.
    pub fn get_f64(&self, name: &str) -> Result<f64, H5Error> {
        self.get_scalar(name)
    }

    /// Reads the scalar `u64` attribute `name`.
    pub fn get_u64(&self, name: &str) -> Result<u64, H5Error> {
        self.get_scalar(name)
    }

    /// Reads the scalar `i64` attribute `name`.
    pub fn get_i64(&self, name: &str) -> Result<i64, H5Error> {
        self.get_scalar(name)
    }

    /// Reads the scalar boolean attribute `name`.
    pub fn get_bool(&self, name: &str) -> Result<bool, H5Error> {
        self.get_scalar(name)
    }

    /// Reads the `u64` attribute `name` as a `u32`, refusing values that do not fit.
    pub fn get_u32(&self, name: &str) -> Result<u32, H5Error> {
        let v = self.get_u64(name)?;
        u32::try_from(v).map_err(|_| self.invalid(self.attr_path(name), format!("{v} does not fit in 32 bits")))
    }

    /// Reads the `u64` attribute `name` as a `usize`.
    pub fn get_usize(&self, name: &str) -> Result<usize, H5Error> {
        let v = self.get_u64(name)?;
        usize::try_from(v).map_err(|_| self.invalid(self.attr_path(name), format!("{v} does not fit in usize")))
    }

    /// Reads the string attribute `name`.
    pub fn get_str(&self, name: &str) -> Result<String, H5Error> {
        Ok(self.get_scalar::<VarLenUnicode>(name)?.as_str().to_owned())
    }

    /// Reads the JSON string attribute `name` into a `T`.
    pub fn get_json<T: DeserializeOwned>(&self, name: &str) -> Result<T, H5Error> {
        let text = self.get_str(name)?;
        serde_json::from_str(&text).map_err(|source| H5Error::Json {
            file: self.file.clone(),
            object: self.attr_path(name),
            source,
        })
    }

    fn write_dataset<T: hdf5::H5Type>(&self, name: &str, values: &[T]) -> Result<(), H5Error> {
        self.check_name(name)?;
        let object = self.child(name);
        let ds = self
            .group
            .new_dataset::<T>()
            .shape([values.len()])
            .create(name)
            .map_err(self.hdf5_err("creating dataset", object.clone()))?;
        if !values.is_empty() {
            ds.write_raw(values).map_err(self.hdf5_err("writing dataset", object))?;
        }
        Ok(())
    }

    fn read_dataset<T: hdf5::H5Type>(&self, name: &str) -> Result<Vec<T>, H5Error> {
        let object = self.child(name);
        if !self.has(name) {
            return Err(self.invalid(object, "no such dataset"));
        }
        let ds = self.group.dataset(name).map_err(self.hdf5_err("opening dataset", object.clone()))?;
        if ds.ndim() != 1 {
            return Err(self.invalid(object, format!("expected a 1-D dataset, found {} dimensions", ds.ndim())));
        }
        if ds.size() == 0 {
            return Ok(Vec::new());
        }
        ds.read_raw::<T>().map_err(self.hdf5_err("reading dataset", object))
    }

    /// Gives the dataset `name` the string attributes `units` and `long_name` of `q`.
    fn label(&self, name: &str, q: &Quantity) -> Result<(), H5Error> {
        let object = self.child(name);
        let ds = self.group.dataset(name).map_err(self.hdf5_err("opening dataset", object.clone()))?;
        for (attr, text) in [("units", q.units), ("long_name", q.long_name)] {
            let at = format!("{object}@{attr}");
            let v = VarLenUnicode::from_str(text).map_err(|e| self.invalid(at.clone(), format!("not storable as an HDF5 string: {e}")))?;
            let a = ds
                .new_attr::<VarLenUnicode>()
                .shape(())
                .create(attr)
                .map_err(self.hdf5_err("creating attribute", at.clone()))?;
            a.write_scalar(&v).map_err(self.hdf5_err("writing attribute", at))?;
        }
        Ok(())
    }

    /// Writes the 1-D `f64` dataset `name` with the `units` and `long_name` of `q`.
    pub fn write_f64s_in(&self, name: &str, values: &[f64], q: &Quantity) -> Result<(), H5Error> {
        self.write_dataset(name, values)?;
        self.label(name, q)
    }

    /// Writes the 1-D `u64` dataset `name` with the `units` and `long_name` of `q`.
    pub fn write_u64s_in(&self, name: &str, values: &[u64], q: &Quantity) -> Result<(), H5Error> {
        self.write_dataset(name, values)?;
        self.label(name, q)
    }

    /// Writes the 1-D boolean dataset `name` with the `long_name` of `q` and `units` `1`.
    pub fn write_bools_in(&self, name: &str, values: &[bool], q: &Quantity) -> Result<(), H5Error> {
        self.write_dataset(name, values)?;
        self.label(name, q)
    }

    /// Makes the 1-D dataset `name` a dimension scale named `name` (`CLASS =
    /// "DIMENSION_SCALE"`, `NAME`): a netCDF-4 reader takes it as the dimension `name` and its
    /// coordinate.
    pub fn make_scale(&self, name: &str) -> Result<(), H5Error> {
        let object = self.child(name);
        let ds = self.group.dataset(name).map_err(self.hdf5_err("opening dataset", object.clone()))?;
        let cname = std::ffi::CString::new(name).map_err(|_| self.invalid(object.clone(), "a NUL in the name"))?;
        // SAFETY: `ds` is an open dataset; the name is NUL-terminated.
        let status = hdf5::sync::sync(|| unsafe { scales::H5DSset_scale(ds.id(), cname.as_ptr()) });
        if status < 0 {
            return Err(self.invalid(object, "H5DSset_scale failed"));
        }
        Ok(())
    }

    /// Attaches the dimension scale `scale` of group `owner` (made by [`H5Group::make_scale`])
    /// to the only dimension of the 1-D dataset `name` of this group.
    pub fn attach_scale(&self, name: &str, owner: &H5Group, scale: &str) -> Result<(), H5Error> {
        let object = self.child(name);
        let ds = self.group.dataset(name).map_err(self.hdf5_err("opening dataset", object.clone()))?;
        let sc = owner.group.dataset(scale).map_err(owner.hdf5_err("opening dataset", owner.child(scale)))?;
        // SAFETY: both are open datasets of one file.
        let status = hdf5::sync::sync(|| unsafe { scales::H5DSattach_scale(ds.id(), sc.id(), 0) });
        if status < 0 {
            return Err(self.invalid(object, format!("H5DSattach_scale of {} failed", owner.child(scale))));
        }
        Ok(())
    }

    /// Attaches the scale `scale` of this group to every other 1-D dataset of this group
    /// and of `also` (subgroups whose rows are the scale's).
    pub fn attach_scale_to_all(&self, scale: &str, also: &[&H5Group]) -> Result<(), H5Error> {
        for g in std::iter::once(self).chain(also.iter().copied()) {
            for name in g.member_names()? {
                if (g.path != self.path || name != scale) && g.is_dataset(&name) && g.group.dataset(&name).is_ok_and(|d| d.ndim() == 1) {
                    g.attach_scale(&name, self, scale)?;
                }
            }
        }
        Ok(())
    }

    /// The string attribute `attr` of the dataset `name` (`units`, `long_name`).
    pub fn dataset_attr_str(&self, name: &str, attr: &str) -> Result<String, H5Error> {
        let object = format!("{}@{attr}", self.child(name));
        let ds = self.group.dataset(name).map_err(self.hdf5_err("opening dataset", object.clone()))?;
        let a = ds.attr(attr).map_err(self.hdf5_err("opening attribute", object.clone()))?;
        Ok(a.read_scalar::<VarLenUnicode>()
            .map_err(self.hdf5_err("reading attribute", object))?
            .as_str()
            .to_owned())
    }

    /// The attribute names of the dataset `name`, sorted.
    pub fn dataset_attr_names(&self, name: &str) -> Result<Vec<String>, H5Error> {
        let object = self.child(name);
        let ds = self.group.dataset(name).map_err(self.hdf5_err("opening dataset", object.clone()))?;
        let mut names = ds.attr_names().map_err(self.hdf5_err("listing attributes of", object))?;
        names.sort();
        Ok(names)
    }

    /// The names of the datasets of this group (the members that are not groups).
    pub fn dataset_names(&self) -> Result<Vec<String>, H5Error> {
        Ok(self.member_names()?.into_iter().filter(|n| self.is_dataset(n)).collect())
    }

    fn is_dataset(&self, name: &str) -> bool {
        matches!(self.group.loc_type_by_name(name), Ok(hdf5::LocationType::Dataset))
    }

    /// Writes the 1-D `f64` dataset `name` (may be empty).
    pub fn write_f64s(&self, name: &str, values: &[f64]) -> Result<(), H5Error> {
        self.write_dataset(name, values)
    }

    /// Writes the 1-D `u64` dataset `name`.
    pub fn write_u64s(&self, name: &str, values: &[u64]) -> Result<(), H5Error> {
        self.write_dataset(name, values)
    }

    /// Writes the 1-D `i64` dataset `name`.
    pub fn write_i64s(&self, name: &str, values: &[i64]) -> Result<(), H5Error> {
        self.write_dataset(name, values)
    }

    /// Writes the 1-D boolean dataset `name` (HDF5 enum `FALSE`/`TRUE`; h5py reads `bool`).
    pub fn write_bools(&self, name: &str, values: &[bool]) -> Result<(), H5Error> {
        self.write_dataset(name, values)
    }

    /// Reads the 1-D `f64` dataset `name`.
    pub fn read_f64s(&self, name: &str) -> Result<Vec<f64>, H5Error> {
        self.read_dataset(name)
    }

    /// Reads the 1-D `u64` dataset `name`.
    pub fn read_u64s(&self, name: &str) -> Result<Vec<u64>, H5Error> {
        self.read_dataset(name)
    }

    /// Reads the 1-D `i64` dataset `name`.
    pub fn read_i64s(&self, name: &str) -> Result<Vec<i64>, H5Error> {
        self.read_dataset(name)
    }

    /// Reads the 1-D boolean dataset `name`.
    pub fn read_bools(&self, name: &str) -> Result<Vec<bool>, H5Error> {
        self.read_dataset(name)
    }
}
