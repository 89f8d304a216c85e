# SPDX-License-Identifier: MIT
# Rewrites the C++ sources' references to the external DESIGN.md and seed-paper.txt into the repository's own
# docs/contracts.md, docs/architecture.md and docs/paper.md (and the decision log's move to docs/decisions.md).
# One-off, for the lead to run and then delete:
#   git grep -l -E 'DESIGN\.md|seed-paper|architecture\.md, chain|shared/recipes' -- src include apps tests bench \
#     | xargs sed -i -f scripts/relink_docs.sed
# Specific rules first (they choose the target file and section), then catch-alls.

# "Real time: threads only at the edges", split over two comment lines (capture/spsc_ring.hpp).
/(DESIGN\.md "Real time: threads$/{
N
s|(DESIGN\.md "Real time: threads\n// only at the edges")|(docs/architecture.md\n// "Data flow and threads")|
}
s|DESIGN\.md "Real time: threads only at the edges"|docs/architecture.md "Data flow and threads"|g
s|DESIGN\.md "Stages as value types, wired in one function"|docs/architecture.md "Stages"|g
s|DESIGN\.md "Shape of the code"|docs/architecture.md|g
s|DESIGN\.md "Layout by feature, not by role"|docs/architecture.md "Folders"|g
s|DESIGN\.md "Errors: clear, and nothing lost"|docs/contracts.md "Commands"|g

# Contracts, by section.
s|DESIGN\.md "Commands"|docs/contracts.md "Commands"|g
s|DESIGN\.md "Output"|docs/contracts.md "Output"|g
s|DESIGN\.md "Network"|docs/contracts.md "Network"|g
s|DESIGN\.md "Configuration"|docs/contracts.md "Configuration files"|g
s|DESIGN\.md "Coordinate frame"|docs/contracts.md "Coordinate frame"|g
s|DESIGN\.md coordinate frame|docs/contracts.md "Coordinate frame"|g
s|DESIGN\.md "Robot middleware, several arrays, speech"|docs/contracts.md "Robot middleware, several arrays, speech"|g
s|(seed-paper\.txt Fig\. 2, DESIGN\.md section 1)|(docs/paper.md Fig. 2; docs/contracts.md)|g
s|(DESIGN\.md section 1)|(docs/contracts.md "Coordinate frame")|g
s|DESIGN\.md section 1|docs/contracts.md|g
s|DESIGN\.md §1|docs/contracts.md|g

# The paper: section, equation and figure numbers stay as they are.
s|seed-paper\.txt,\{0,1\} \(eq\.\|eqs\.\|Fig\.\|section\|sec\.\)|docs/paper.md \1|g
s|seed-paper\.txt|docs/paper.md|g

# The decision log moved out of architecture.md.
s|docs/architecture\.md, chain step 2,|docs/decisions.md, "The chain" step 2,|g
s|docs/architecture\.md "Decisions"|docs/decisions.md|g

# Anything else that still names DESIGN.md: the contracts.
s|DESIGN\.md|docs/contracts.md|g

# The test set-up recipe outside the repository: docs/jack.md describes the server the tests start.
s|(\.\./shared/recipes\.md section 1)|(docs/jack.md "Testing with a server")|g
