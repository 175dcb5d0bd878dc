<!-- A scene written as Blender's Mitsuba exporter writes one (rotate/translate camera
     transforms, principled materials with every parameter spelled out, zeros included,
     twosided around an opaque principled, a normal map around one, space-separated
     rgb values, ids and refs), checked against Mitsuba 3.9.1. -->
<scene version="3.0.0">
	<default name="spp" value="64"/>
	<default name="resx" value="120"/>
	<default name="resy" value="80"/>
	<integrator type="path">
		<integer name="max_depth" value="12"/>
	</integrator>
	<sensor type="perspective" id="Camera">
		<string name="fov_axis" value="x"/>
		<float name="fov" value="39.597755"/>
		<float name="principal_point_offset_x" value="0.000000"/>
		<float name="principal_point_offset_y" value="-0.000000"/>
		<float name="near_clip" value="0.100000"/>
		<float name="far_clip" value="100.000000"/>
		<transform name="to_world">
			<rotate x="1" angle="-153.5592908827048"/>
			<rotate y="1" angle="-46.691938147394204"/>
			<rotate z="1" angle="-179.999991348578"/>
			<translate value="7.358891 4.958309 6.925791"/>
		</transform>
		<sampler type="independent">
			<integer name="sample_count" value="$spp"/>
		</sampler>
		<film type="hdrfilm">
			<integer name="width" value="$resx"/>
			<integer name="height" value="$resy"/>
		</film>
	</sensor>
	<bsdf type="twosided" id="mat-Floor">
		<bsdf type="principled">
			<texture type="bitmap" name="base_color">
				<string name="filename" value="../geometry/marker.png"/>
			</texture>
			<float name="spec_tint" value="0.000000"/>
			<float name="spec_trans" value="0.000000"/>
			<float name="metallic" value="0.000000"/>
			<float name="anisotropic" value="0.000000"/>
			<float name="roughness" value="0.500000"/>
			<float name="sheen" value="0.000000"/>
			<float name="sheen_tint" value="0.500000"/>
			<float name="clearcoat" value="0.000000"/>
			<float name="clearcoat_gloss" value="0.173205"/>
			<float name="specular" value="0.500000"/>
		</bsdf>
	</bsdf>
	<bsdf type="normalmap" id="mat-Bumpy">
		<texture name="normalmap" type="bitmap">
			<boolean name="raw" value="true"/>
			<string name="filename" value="ripples.png"/>
		</texture>
		<bsdf type="principled">
			<rgb value="0.800000 0.200000 0.100000" name="base_color"/>
			<float name="metallic" value="0.700000"/>
			<float name="roughness" value="0.300000"/>
			<float name="specular" value="0.500000"/>
			<float name="clearcoat" value="0.400000"/>
			<float name="clearcoat_gloss" value="0.800000"/>
		</bsdf>
	</bsdf>
	<bsdf type="principled" id="mat-Glass">
		<rgb value="1.000000 1.000000 1.000000" name="base_color"/>
		<float name="spec_trans" value="1.000000"/>
		<float name="eta" value="1.450000"/>
		<float name="roughness" value="0.100000"/>
	</bsdf>
	<emitter type="envmap" id="World">
		<string name="filename" value="sky.exr"/>
		<float name="scale" value="1.000000"/>
	</emitter>
	<emitter type="point">
		<point name="position" x="4.076245" y="5.903862" z="-1.005454"/>
		<rgb value="79.577469 79.577469 79.577469" name="intensity"/>
	</emitter>
	<shape type="ply" id="Floor">
		<string name="filename" value="../geometry/quad.ply"/>
		<transform name="to_world"><scale value="6"/><rotate x="1" angle="-90"/></transform>
		<ref id="mat-Floor" name="bsdf"/>
	</shape>
	<shape type="sphere" id="Ball">
		<point name="center" x="0" y="1" z="0"/>
		<float name="radius" value="1"/>
		<ref id="mat-Bumpy" name="bsdf"/>
	</shape>
	<shape type="cube" id="Box">
		<transform name="to_world"><scale value="0.6"/><translate x="2" y="0.6" z="1.5"/></transform>
		<ref id="mat-Glass" name="bsdf"/>
	</shape>
</scene>
