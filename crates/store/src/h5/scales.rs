//! HDF5's dimension scales (the high-level library, `H5DS`, which hdf5-metno does not wrap):
//! what netCDF-4 readers (h5netcdf, xarray) take as named dimensions.

use std::ffi::{c_char, c_int, c_uint, c_void};

use hdf5_sys::h5::{herr_t, htri_t};
use hdf5_sys::h5i::hid_t;

pub type Visitor = extern "C" fn(did: hid_t, dim: c_uint, dsid: hid_t, data: *mut c_void) -> herr_t;

#[link(name = "hdf5_hl")]
unsafe extern "C" {
    pub fn H5DSset_scale(dsid: hid_t, dimname: *const c_char) -> herr_t;
    pub fn H5DSattach_scale(did: hid_t, dsid: hid_t, idx: c_uint) -> herr_t;
    pub fn H5DSis_scale(did: hid_t) -> htri_t;
    pub fn H5DSget_scale_name(did: hid_t, name: *mut c_char, size: usize) -> isize;
    pub fn H5DSiterate_scales(did: hid_t, dim: c_uint, idx: *mut c_int, visitor: Visitor, data: *mut c_void) -> herr_t;
}

/// The path of every scale attached to each dimension of `did`, as text
/// (`0:/profiles/chi;`), with `scale:NAME;` first when `did` is a scale itself.
pub fn describe(did: hid_t, ndim: usize) -> String {
    extern "C" fn visit(_did: hid_t, _dim: c_uint, dsid: hid_t, data: *mut c_void) -> herr_t {
        // SAFETY: `data` is the `Vec<String>` passed below, alive for the iteration.
        let out = unsafe { &mut *(data as *mut Vec<String>) };
        let mut buf = vec![0u8; 1024];
        // SAFETY: the buffer holds `buf.len()` bytes; HDF5 writes a NUL-terminated name.
        let n = unsafe { hdf5_sys::h5i::H5Iget_name(dsid, buf.as_mut_ptr().cast(), buf.len()) };
        buf.truncate(n.max(0) as usize);
        out.push(String::from_utf8_lossy(&buf).into_owned());
        0
    }
    hdf5::sync::sync(|| {
        let mut text = String::new();
        // SAFETY: `did` is an open dataset of the caller; buffers are sized as passed.
        unsafe {
            if H5DSis_scale(did) > 0 {
                let mut buf = vec![0u8; 1024];
                let n = H5DSget_scale_name(did, buf.as_mut_ptr().cast(), buf.len());
                buf.truncate(n.max(0) as usize);
                text.push_str(&format!("scale:{};", String::from_utf8_lossy(&buf)));
            }
            for dim in 0..ndim {
                let mut names: Vec<String> = Vec::new();
                H5DSiterate_scales(did, dim as c_uint, std::ptr::null_mut(), visit, (&mut names as *mut Vec<String>).cast());
                for name in names {
                    text.push_str(&format!("{dim}:{name};"));
                }
            }
        }
        text
    })
}
