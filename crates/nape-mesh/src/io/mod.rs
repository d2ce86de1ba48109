//! Reading and writing mesh files (to be written).
