//! Conversions at the JavaScript boundary: errors as exceptions with a `kind`, option objects in
//! and result objects out through serde-wasm-bindgen.

use serde::Serialize;
use serde::de::DeserializeOwned;
use wasm_bindgen::JsValue;

/// What every binding returns: a value, or the exception JavaScript receives.
pub type JsResult<T> = Result<T, JsValue>;

/// A JavaScript `Error` named `MmplaceError` with `message` and a stable `kind` (the facade's
/// [`mmplace::Error::kind`], or `"options"` for a malformed option object).
pub fn js_error(kind: &str, message: &str) -> JsValue {
    let error = js_sys::Error::new(message);
    error.set_name("MmplaceError");
    // Setting a property on a fresh Error object cannot fail.
    let _ = js_sys::Reflect::set(&error, &JsValue::from_str("kind"), &JsValue::from_str(kind));
    error.into()
}

/// A facade error as a JavaScript exception.
pub fn error(e: &mmplace::Error) -> JsValue {
    js_error(e.kind(), &e.to_string())
}

/// A result object: maps as plain objects, 64-bit integers as numbers (counters stay far below
/// 2^53), `None` as `null` — what `JSON.stringify` and `postMessage` handle.
pub fn to_js<T: Serialize + ?Sized>(value: &T) -> JsResult<JsValue> {
    value
        .serialize(&serde_wasm_bindgen::Serializer::json_compatible())
        .map_err(|e| js_error("internal", &format!("converting a result for JavaScript: {e}")))
}

/// An option object (`undefined` or `null` means all defaults), refused with `kind: "options"`
/// naming `what` and the field serde could not take.
pub fn from_js<T: DeserializeOwned + Default>(value: JsValue, what: &str) -> JsResult<T> {
    if value.is_undefined() || value.is_null() {
        return Ok(T::default());
    }
    from_json_of(&value, what)
}

/// Option objects go through their JSON text: serde-wasm-bindgen reads only the fields a struct
/// names, so a misspelt option would pass unnoticed; serde_json refuses unknown fields, and a
/// NaN (which JSON writes as null) is refused where a number is due.
fn from_json_of<T: DeserializeOwned>(value: &JsValue, what: &str) -> JsResult<T> {
    let text = js_sys::JSON::stringify(value)
        .ok()
        .and_then(|t| t.as_string())
        .ok_or_else(|| js_error("options", &format!("{what} is not a plain object")))?;
    serde_json::from_str(&text).map_err(|e| js_error("options", &format!("{what}: {e}")))
}

/// A required object, refused with `kind: "options"` naming `what` when missing or malformed.
pub fn from_js_required<T: DeserializeOwned>(value: JsValue, what: &str) -> JsResult<T> {
    if value.is_undefined() || value.is_null() {
        return Err(js_error("options", &format!("{what} is missing")));
    }
    from_json_of(&value, what)
}
