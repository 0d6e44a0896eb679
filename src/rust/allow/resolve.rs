//! Loading the crate's modules and resolving names through them (`use`
//! items, block-scoped locals), and the walk over every reached function
//! and `const`.

use super::*;

impl Crate {
    pub(super) fn load(root: &Path, crate_name: &str) -> Result<Crate, Refusal> {
        let mut c = Crate {
            name: crate_name.into(),
            modules: BTreeMap::new(),
            crate_methods: HashMap::new(),
            trait_impls: Vec::new(),
            macro_rules: BTreeSet::new(),
            queue: Vec::new(),
            done: BTreeSet::new(),
            used_types: BTreeSet::new(),
            checked_modules: BTreeSet::new(),
        };
        let dir = root.parent().unwrap_or(Path::new(".")).to_path_buf();
        c.load_file(root, Vec::new(), dir, Vec::new())?;
        Ok(c)
    }

    /// A module file; `dir`: where its `mod x;` children live.
    pub(super) fn load_file(
        &mut self,
        file: &Path,
        path: Vec<String>,
        dir: PathBuf,
        mut attrs: Vec<syn::Attribute>,
    ) -> Result<(), Refusal> {
        let text = std::fs::read_to_string(file).map_err(|e| refusal_io(file, e))?;
        let ast = syn::parse_file(&text).map_err(|e| refusal_io(file, e))?;
        attrs.extend(ast.attrs);
        self.add_items(file, path, dir, ast.items, attrs)
    }

    pub(super) fn add_items(
        &mut self,
        file: &Path,
        path: Vec<String>,
        dir: PathBuf,
        items: Vec<Item>,
        attrs: Vec<syn::Attribute>,
    ) -> Result<(), Refusal> {
        for i in &items {
            self.note_definitions(file, i);
            let Item::Mod(m) = i else { continue };
            if is_cfg_test(&m.attrs) {
                continue;
            }
            let mut child = path.clone();
            child.push(m.ident.to_string());
            if m.attrs.iter().any(|a| a.path().is_ident("path")) {
                // Resolved lazily: reached code in it is refused at lookup.
                continue;
            }
            let sub = dir.join(m.ident.to_string());
            match &m.content {
                Some((_, inner)) => {
                    self.add_items(file, child, sub, inner.clone(), m.attrs.clone())?
                }
                None => {
                    let a = dir.join(format!("{}.rs", m.ident));
                    let b = sub.join("mod.rs");
                    if a.is_file() {
                        self.load_file(&a, child, sub, m.attrs.clone())?;
                    } else if b.is_file() {
                        self.load_file(&b, child, sub, m.attrs.clone())?;
                    }
                }
            }
        }
        self.modules.insert(
            path,
            Module {
                file: file.to_path_buf(),
                items,
                attrs,
            },
        );
        Ok(())
    }

    pub(super) fn note_definitions(&mut self, file: &Path, i: &Item) {
        let at = |s: Span| (file.to_path_buf(), line(s));
        match i {
            Item::Impl(imp) => {
                for ii in &imp.items {
                    if let syn::ImplItem::Fn(f) = ii {
                        self.crate_methods
                            .entry(f.sig.ident.to_string())
                            .or_insert_with(|| at(f.sig.ident.span()));
                    }
                }
                if imp.trait_.is_some() {
                    if let Type::Path(tp) = &*imp.self_ty {
                        if let Some(s) = tp.path.segments.last() {
                            self.trait_impls.push((
                                s.ident.to_string(),
                                file.to_path_buf(),
                                line(imp.impl_token.span()),
                            ));
                        }
                    }
                }
            }
            Item::Trait(t) => {
                for ti in &t.items {
                    if let syn::TraitItem::Fn(f) = ti {
                        self.crate_methods
                            .entry(f.sig.ident.to_string())
                            .or_insert_with(|| at(f.sig.ident.span()));
                    }
                }
            }
            Item::Macro(m) => {
                if let Some(id) = &m.ident {
                    self.macro_rules.insert(id.to_string());
                }
            }
            _ => {}
        }
    }

    /// Items named `name` in `module` (outside `#[cfg(test)]`).
    pub(super) fn items_named<'a>(&'a self, module: &[String], name: &str) -> Vec<&'a Item> {
        self.modules
            .get(module)
            .map(|m| {
                m.items
                    .iter()
                    .filter(|i| {
                        item_name(i).map(|(n, _)| n == name).unwrap_or(false)
                            && !is_cfg_test(item_attrs(i))
                    })
                    .collect()
            })
            .unwrap_or_default()
    }

    pub(super) fn has_variant(&self, module: &[String], e: &str, v: &str) -> bool {
        self.items_named(module, e)
            .iter()
            .any(|i| matches!(i, Item::Enum(en) if en.variants.iter().any(|x| x.ident == v)))
    }

    pub(super) fn lookup(&self, module: &[String], name: &str) -> Option<Def> {
        let items = self.items_named(module, name);
        match items.as_slice() {
            [one] => item_name(one).map(|(_, d)| d),
            [] => None,
            _ => Some(Def::Other("item defined more than once (under `cfg`)")),
        }
    }

    /// Resolve a path written in `module` (segments, generic args ignored).
    pub(super) fn resolve(&self, module: &[String], segs: &[String], scope: &Scope) -> Res {
        if segs.len() == 1 {
            let s = &segs[0];
            if scope.is_local(s) {
                return Res::Local;
            }
            if scope.generics.contains(s) {
                return Res::Generic;
            }
        } else if scope.generics.contains(&segs[0]) {
            return Res::Generic;
        }
        let (mut base, rest): (Vec<String>, &[String]) = match segs[0].as_str() {
            "crate" => (Vec::new(), &segs[1..]),
            s if s == self.name => (Vec::new(), &segs[1..]),
            "self" => (module.to_vec(), &segs[1..]),
            "super" => {
                let mut m = module.to_vec();
                let mut i = 0;
                while segs.get(i).map(|s| s == "super").unwrap_or(false) {
                    m.pop();
                    i += 1;
                }
                (m, &segs[i..])
            }
            _ => return self.resolve_relative(module, segs, 0),
        };
        if rest.is_empty() {
            return Res::Crate(base.clone(), String::new(), Def::Mod);
        }
        // Absolute within the crate: walk modules.
        for (i, s) in rest.iter().enumerate() {
            match self.lookup(&base, s) {
                Some(Def::Mod) if i + 1 < rest.len() => base.push(s.clone()),
                Some(Def::Enum)
                    if i + 2 == rest.len() && self.has_variant(&base, s, &rest[i + 1]) =>
                {
                    return Res::Variant(base, s.clone());
                }
                Some(d) if i + 1 == rest.len() => return Res::Crate(base, s.clone(), d),
                // `W::new`, `E::make`: an associated item of a crate type.
                Some(_) => {
                    return Res::Crate(
                        base,
                        rest[i..].join("::"),
                        Def::Other("function or constant of a crate type's `impl`"),
                    )
                }
                None => {
                    // Perhaps imported into that module.
                    return self.resolve_relative(&base, &rest[i..], 0);
                }
            }
        }
        Res::External(segs.join("::"))
    }

    /// A path whose first segment is looked up in `module`: its items, then
    /// its `use` imports, then the prelude / extern crates.
    pub(super) fn resolve_relative(&self, module: &[String], segs: &[String], depth: usize) -> Res {
        if depth > 16 {
            return Res::External(segs.join("::"));
        }
        let first = &segs[0];
        if self.lookup(module, first).is_some() {
            let mut abs = vec!["crate".to_string()];
            abs.extend(module.iter().cloned());
            abs.extend(segs.iter().cloned());
            return self.resolve(module, &abs, &Scope::default());
        }
        let u = self
            .modules
            .get(module)
            .map(|m| uses(&m.items))
            .unwrap_or_default();
        for (name, full, glob, _) in &u {
            if !glob && name == first {
                let mut p = full.clone();
                p.extend(segs[1..].iter().cloned());
                return self.resolve_use_path(module, &p, depth);
            }
        }
        for (_, full, glob, _) in &u {
            if *glob {
                let mut p = full.clone();
                p.extend(segs.iter().cloned());
                match self.resolve_use_path(module, &p, depth) {
                    Res::External(e) if !external_allowed(&e) => {}
                    r => return r,
                }
            }
        }
        Res::External(segs.join("::"))
    }

    /// A path as written in a `use` of `module` (2018 edition: crate-relative
    /// only with `crate`/`self`/`super`/the crate's name, or a module of the
    /// crate root in scope).
    pub(super) fn resolve_use_path(&self, module: &[String], p: &[String], depth: usize) -> Res {
        match p[0].as_str() {
            "crate" | "self" | "super" => self.resolve(module, p, &Scope::default()),
            s if s == self.name => self.resolve(module, p, &Scope::default()),
            _ if self.lookup(module, &p[0]).is_some() => {
                self.resolve_relative(module, p, depth + 1)
            }
            _ => Res::External(p.join("::")),
        }
    }

    pub(super) fn check_used_types(&self) -> Result<(), Refusal> {
        for (m, t) in &self.used_types {
            if let Some((_, file, l)) = self.trait_impls.iter().find(|(n, _, _)| n == t) {
                let mut full = vec![self.name.clone()];
                full.extend(m.iter().cloned());
                full.push(t.clone());
                return Err(Refusal {
                    construct: format!("a trait `impl` for `{t}`, a type the reached code uses"),
                    file: file.clone(),
                    line: *l,
                    function: full.join("::"),
                    fix: "operators, `Drop`, `Deref` and other trait methods of crate types run crate code the \
                          checker does not see through; use plain functions and derived traits"
                        .into(),
                });
            }
        }
        Ok(())
    }

    pub(super) fn module_file(&self, m: &[String]) -> PathBuf {
        self.modules
            .get(m)
            .map(|m| m.file.clone())
            .unwrap_or_default()
    }

    /// Every `use` of a module with reached code must stay inside the crate
    /// or the allowed external paths.
    pub(super) fn check_module_uses(
        &mut self,
        m: &[String],
        function: &str,
    ) -> Result<(), Refusal> {
        if !self.checked_modules.insert(m.to_vec()) {
            return Ok(());
        }
        let file = self.module_file(m);
        // The attributes of the module and its ancestors (an attribute
        // macro on a `mod` rewrites everything in it).
        for k in 0..=m.len() {
            let mm = &self.modules[&m[..k]];
            let mctx = Ctx {
                module: &m[..k],
                file: &mm.file,
                function: function.into(),
            };
            self.attrs(&mctx, &mm.attrs)?;
            if let Some(Item::ExternCrate(x)) =
                mm.items.iter().find(|i| matches!(i, Item::ExternCrate(_)))
            {
                return Err(self.refuse(
                    &mctx,
                    format!("`extern crate {}`", x.ident),
                    x.span(),
                    "name dependencies in Cargo.toml (an `extern crate .. as ..` can rename another crate to one the allow-list trusts)",
                ));
            }
        }
        let items = &self.modules[m].items;
        for (_, full, glob, l) in uses(items) {
            let mut shown = full.join("::");
            if glob {
                shown.push_str("::*");
            }
            match self.resolve_use_path(m, &full, 0) {
                Res::External(e) => {
                    let ok = if glob {
                        external_allowed(&format!("{e}::X"))
                    } else {
                        external_allowed(&e)
                    };
                    if !ok {
                        return Err(Refusal {
                            construct: format!("`use {shown}`"),
                            file,
                            line: l,
                            function: function.into(),
                            fix: "in a module with reached code, import only from the crate, `portcheck_float`, \
                                  `std::f64`/`std::cmp::Ordering` (other imports can bring \
                                  methods into scope that the checker does not see through)"
                                .into(),
                        });
                    }
                }
                Res::Crate(_, _, Def::Other(kind)) => {
                    return Err(Refusal {
                        construct: format!("`use {shown}` (a {kind})"),
                        file,
                        line: l,
                        function: function.into(),
                        fix: "reached code may import the crate's functions, constants, structs, enums and modules"
                            .into(),
                    })
                }
                _ => {}
            }
        }
        Ok(())
    }

    pub(super) fn check_fn(&mut self, m: &[String], name: &str) -> Result<(), Refusal> {
        if !self.done.insert((m.to_vec(), name.to_string())) {
            return Ok(());
        }
        let mut full = vec![self.name.clone()];
        full.extend(m.iter().cloned());
        full.push(name.to_string());
        let function = full.join("::");
        self.check_module_uses(m, &function)?;
        let file = self.module_file(m);
        let f = match self.items_named(m, name).as_slice() {
            [Item::Fn(f)] => syn::ItemFn::clone(f),
            _ => {
                return Err(Refusal {
                    construct: format!("`{function}` (not one function of the crate)"),
                    file,
                    line: 1,
                    function,
                    fix: "call functions defined once in the crate's modules".into(),
                })
            }
        };
        let ctx = Ctx {
            module: m,
            file: &file,
            function,
        };
        let mut found = Found::default();
        let mut scope = Scope::default();
        scope.locals.push(Vec::new());
        self.check_sig(&ctx, &f.attrs, &f.sig, &mut scope, &mut found)?;
        self.block(&ctx, &f.block, &mut scope, &mut found)?;
        self.queue.extend(found.fns);
        for (m, c) in found.consts {
            self.check_const(&m, &c)?;
        }
        Ok(())
    }

    pub(super) fn check_const(&mut self, m: &[String], name: &str) -> Result<(), Refusal> {
        if !self.done.insert((m.to_vec(), format!("const {name}"))) {
            return Ok(());
        }
        let mut full = vec![self.name.clone()];
        full.extend(m.iter().cloned());
        full.push(name.to_string());
        let file = self.module_file(m);
        let Some(Item::Const(c)) = self.items_named(m, name).first().map(|i| (*i).clone()) else {
            return Ok(());
        };
        let ctx = Ctx {
            module: m,
            file: &file,
            function: full.join("::"),
        };
        self.check_module_uses(m, &ctx.function)?;
        let mut found = Found::default();
        let mut scope = Scope::default();
        scope.locals.push(Vec::new());
        self.attrs(&ctx, &c.attrs)?;
        self.ty(&ctx, &c.ty, &scope, &mut found)?;
        self.expr(&ctx, &c.expr, &mut scope, &mut found)?;
        self.queue.extend(found.fns);
        for (m, c) in found.consts {
            self.check_const(&m, &c)?;
        }
        Ok(())
    }
}
