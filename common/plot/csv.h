// Reading the columns a plot needs from a CSV file.
//
// The first line is the header (required); each later non-empty line is one row with as many fields
// as the header. Fields are separated by ',' and may be double-quoted ("a, b", "say ""hi"""); a
// trailing '\r' (CRLF files) is ignored; a field cannot span lines. Numbers are parsed strictly
// (std::from_chars, the whole cell, finite): "1e3" and "-0.5" are numbers, " 1", "1,5", "nan", ""
// are not. Errors are invalid_argument and name the file and line, and the column for a bad cell:
// "runs.csv:7: column 'eval_f1': 'abc' is not a number".
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "common/status.h"

namespace pianola::plot {

struct CsvColumns {
  std::vector<std::vector<std::string>> text;  // text[i][row]: the column text_columns[i]
  std::vector<std::vector<double>> numbers;    // numbers[i][row]: the column number_columns[i]
  std::vector<int> lines;                      // lines[row]: the row's line in the file (1 = header)
};

// The columns named (a name may be asked for both as text and as a number) of the CSV `content`;
// `what` (the file name) starts every error.
Result<CsvColumns> parse_csv_columns(std::string_view content, const std::string& what,
                                     const std::vector<std::string>& text_columns,
                                     const std::vector<std::string>& number_columns);

// The same for the file at `path`; a file that cannot be read is not_found/internal, naming it.
Result<CsvColumns> read_csv_columns(const std::string& path, const std::vector<std::string>& text_columns,
                                    const std::vector<std::string>& number_columns);

}  // namespace pianola::plot
