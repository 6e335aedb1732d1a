//! Reading versioned JSON files with errors that name the JSON path.

/// Where and why a JSON document failed to deserialize.
pub(crate) struct JsonError {
    /// JSON path of the failure, `.` for the document itself.
    pub path: String,
    pub line: usize,
    pub column: usize,
    pub msg: String,
}

/// Deserialize `text`, reporting the path of the first bad field.
pub(crate) fn from_str<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, JsonError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        // serde_path_to_error writes "?" for a segment it could not name
        // (e.g. inside a truncated object): report the known parent.
        let raw = e.path().to_string();
        let path = raw.trim_end_matches('?').trim_end_matches('.').to_string();
        let inner = e.into_inner();
        JsonError {
            path: if path.is_empty() { ".".into() } else { path },
            line: inner.line(),
            column: inner.column(),
            msg: inner.to_string(),
        }
    })
}
