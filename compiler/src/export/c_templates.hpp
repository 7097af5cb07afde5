#pragma once
// Internal to epc export (compiler/src/export): the fixed C text of an export.
namespace epc::compiler::export_detail {

/// NAME.c: the query over the generated tables. Placeholders: @P@ (the export's name), @U@
/// (its upper-case form), @SQRT@ and @FABS@ (the precision's square root and absolute value).
extern const char* const kQuerySourceTemplate;

}  // namespace epc::compiler::export_detail
